"""Pipelines from Python: inputs as arrays, overrides, sweeps and their
report, errors with locations; and the GIL released while operators run."""

import threading
import time
from pathlib import Path

import numpy as np
import pytest

import mmpipe
from conftest import ROOT, noise

MGT = ROOT / "pipelines" / "mgt.toml"


def test_the_shipped_demo_runs_and_reports_its_sweep(tmp_path):
    result = mmpipe.Pipeline.load(MGT).run(output_dir=tmp_path)
    sweep = result.sweep
    assert sweep.column == "fraction_of_max" and sweep.goal == "minimize"
    assert sweep.best_value == 0.2 and not sweep.at_edge
    rows = sweep.rows()
    assert len(rows) == 18 and rows[sweep.best]["best"]
    assert rows[sweep.best]["score.delta_p"] == min(r["score.delta_p"] for r in rows)
    assert (tmp_path / "segmentation.png").is_file()
    assert str(tmp_path / "segmentation.png") in result.files
    assert result["binary"].dtype == np.uint8


def test_a_sweep_writes_the_same_trials_table_and_chart_as_the_command(cli, tmp_path):
    result = mmpipe.Pipeline.load(MGT).run(output_dir=tmp_path / "py")
    for ext in ("csv", "md", "svg", "png"):
        assert str(tmp_path / "py" / f"mgt-trials.{ext}") in result.files, ext
    cli("run", MGT, "--output-dir", tmp_path / "cli")
    for name in ("mgt-trials.csv", "mgt-trials.md", "segmentation.png", "symbols.png"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    table = (tmp_path / "py" / "mgt-trials.csv").read_text().splitlines()
    assert len(table) == 1 + len(result.sweep.trials)


def test_a_sweep_at_the_end_of_its_range_says_so(tmp_path):
    result = mmpipe.Pipeline.load(MGT).run(
        set={"sweep.range": {"start": 0.4, "stop": 0.95, "step": 0.05}}, output_dir=tmp_path
    )
    assert result.sweep.at_edge
    assert result.sweep.edge["side"] == "lowest"
    assert result.sweep.edge["widen_to"] == 0.35
    assert "widen the range to 0.35" in result.sweep.edge["message"]


def test_inputs_replace_the_default_generator_and_its_ground_truth():
    scene = mmpipe.ops.scene(width=96, height=80, seed=4)
    pipeline = mmpipe.Pipeline.load(ROOT / "pipelines" / "landmap.toml")
    room = mmpipe.ops.room(width=120, height=90, seed=2)
    result = pipeline.run(inputs={"image": room.image}, set=["view.scale=0.25"], output_dir=None, threads=1)
    assert any("left out `room`, `save_truth`" in n for n in result.notes), result.notes
    assert not any(f.endswith("ground-truth.png") for f in result.files)
    mgt = mmpipe.Pipeline.load(MGT).run(inputs={"image": scene.image, "ideal": scene.ideal}, set={"smooth.sigma": 1.5})
    assert mgt.sweep.best_value is not None


def test_from_str_with_overrides_and_the_same_result_as_the_operators():
    text = """
[pipeline]
name = "smooth then erode"
inputs = { image = "src.image" }

[nodes.src]
op = "scene"
width = 16
height = 16

[nodes.smooth]
op = "gaussian"
inputs = { image = "src.image" }
sigma = 1.0

[nodes.eroded]
op = "erode"
inputs = { image = "smooth" }
se = "square:3"
"""
    img = noise((50, 70), np.uint16)
    result = mmpipe.Pipeline.from_str(text).run(inputs={"image": img}, set={"smooth.sigma": 2.0})
    expected = mmpipe.ops.erode(mmpipe.ops.gaussian(img, sigma=2.0), se="square:3")
    assert np.array_equal(result["eroded"], expected)
    assert result["eroded"].dtype == np.uint16
    assert result.sweep is None


def test_an_invalid_pipeline_raises_with_file_line_column_and_problems():
    text = '[nodes.a]\nop = "scene"\n\n[nodes.b]\nop = "erodee"\ninputs = { image = "a.image" }\n'
    with pytest.raises(mmpipe.PipelineError) as info:
        mmpipe.Pipeline.from_str(text, name="broken.toml").run()
    error = info.value
    assert "unknown operator `erodee`" in str(error)
    assert "broken.toml:5:6" in str(error)
    assert "did you mean `erode`?" in str(error)
    (problem,) = error.problems
    assert problem.code == "mmpipe::unknown_op" and problem.location == "broken.toml:5:6"
    with pytest.raises(mmpipe.PipelineError, match="no input named `picture`"):
        mmpipe.Pipeline.load(MGT).run(inputs={"picture": noise((8, 8), np.uint8)})
    with pytest.raises(mmpipe.PipelineError, match="names node `smoth`, which the pipeline does not have"):
        mmpipe.Pipeline.load(MGT).check(set={"smoth.sigma": 2})
    # A float image where only 8-bit is accepted: refused before running.
    with pytest.raises(mmpipe.PipelineError, match="gray8"):
        mmpipe.Pipeline.load(MGT).check(inputs={"image": noise((8, 8), np.uint8), "ideal": noise((8, 8), np.float32)})


def test_a_failing_node_raises_operator_error_naming_it():
    scene = mmpipe.ops.scene(width=40, height=30)
    with pytest.raises(mmpipe.OperatorError) as info:
        mmpipe.Pipeline.load(MGT).run(inputs={"image": scene.image, "ideal": np.zeros((31, 40), np.uint8)})
    assert info.value.node in ("score", "ideal_edges", "symbols", "binary")


def test_two_python_threads_run_operators_at_once():
    """The GIL is released while an operator runs: two threads' calls overlap
    in time (with the GIL held they could only run one after the other)."""
    img = noise((1500, 1500), np.uint8)
    mmpipe.ops.erode(img[:8, :8], se="disk:1", threads=1)
    spans = {}
    barrier = threading.Barrier(2)

    def work(name):
        barrier.wait()
        start = time.perf_counter()
        mmpipe.ops.erode(img, se="disk:12", threads=1)
        spans[name] = (start, time.perf_counter())

    threads = [threading.Thread(target=work, args=(n,)) for n in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (a0, a1), (b0, b1) = spans["a"], spans["b"]
    assert a0 < b1 and b0 < a1, f"the calls did not overlap: {spans}"


def make_pairs(folder, seeds):
    """A data set of generated scenes and their exact ideal masks, as an
    index CSV with a dataset column."""
    (folder / "images").mkdir(parents=True)
    (folder / "masks").mkdir()
    lines = ["dataset,id,image,mask"]
    for i, seed in enumerate(seeds):
        scene = mmpipe.ops.scene(width=80, height=60, seed=seed)
        mmpipe.ops.save(scene.image, path=str(folder / "images" / f"s{seed}.png"))
        mmpipe.ops.save(scene.ideal, path=str(folder / "masks" / f"s{seed}.png"))
        lines.append(f"{'a' if i % 2 else 'b'},s{seed},images/s{seed}.png,masks/s{seed}.png")
    lines.append("b,broken,images/missing.png,masks/missing.png")
    (folder / "index.csv").write_text("\n".join(lines) + "\n")
    return folder / "index.csv"


def test_calibrate_finds_what_the_command_line_finds(cli, tmp_path):
    index = make_pairs(tmp_path / "data", [1, 2, 3, 4])
    found = mmpipe.calibrate(MGT, index, group_by="dataset", threads=2)
    assert found.measured == 4 and found.skipped == 1
    (broken,) = [p for p in found.pairs if p["error"]]
    assert broken["id"] == "b/broken" and "missing.png" in broken["error"]
    assert [g["name"] for g in found.groups] == ["a", "b"]
    cli("calibrate", MGT, "--pairs", index, "--group-by", "dataset", "--output-dir", tmp_path / "cli")
    table = (tmp_path / "cli" / "calibration.csv").read_text().splitlines()
    assert len(table) == 1 + len(found.values)
    for row, line in zip(found.rows(), table[1:]):
        cells = line.split(",")
        assert float(cells[0]) == pytest.approx(row[found.column])
        assert float(cells[1]) == row["mean"], "the same means, to the last bit"
        assert int(cells[2]) == row["pairs"]
        assert [float(c) for c in cells[3:]] == [row["a"], row["b"]]
    best = min(range(len(found.values)), key=lambda i: found.overall[i]["mean"])
    assert found.best == best and found.best_value == found.values[best]
    assert found.best_override.startswith("symbols.threshold=")


def test_calibrate_refuses_a_pipeline_without_a_sweep(tmp_path):
    index = make_pairs(tmp_path / "data", [1])
    text = MGT.read_text().split("[sweep]")[0]
    with pytest.raises(ValueError, match=r"needs a pipeline with a \[sweep\]"):
        mmpipe.Pipeline.from_str(text, base_dir=MGT.parent).calibrate(index)
