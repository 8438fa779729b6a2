"""Operators as functions: schemas, signatures, every operator against the
command line, the dtype matrix, views, and every error case."""

import inspect
import json

import pickle

import numpy as np
import pytest

import mmpipe
from conftest import blobs, cli_apply, noise, same_bits

# (operator, inputs by port, parameters): each is run through Python and
# through `mmpipe apply` on the same .npy files.
IMAGE_CASES = [
    ("erode", {"image": "u8"}, {"se": "disk:3"}),
    ("dilate", {"image": "u16"}, {"se": "rect:5x3"}),
    ("opening", {"image": "f32"}, {"se": "cross:5"}),
    ("closing", {"image": "u8"}, {"se": "square:7"}),
    ("tophat", {"image": "u8"}, {"se": "disk:2"}),
    ("blackhat", {"image": "f32"}, {"se": "square:3"}),
    ("gradient", {"image": "u8"}, {"se": "square:3"}),
    ("laplacian", {"image": "f32"}, {"se": "disk:1"}),
    ("gaussian", {"image": "u8"}, {"sigma": 1.7, "output": "grayf32"}),
    ("gaussian", {"image": "f32"}, {"sigma": 2.5, "border": "reflect"}),
    ("variance", {"image": "u8"}, {"size": 5}),
    ("invert", {"image": "u16"}, {}),
    ("threshold", {"image": "u8"}, {"threshold": {"value": 100}}),
    ("distance_transform", {"image": "mask"}, {}),
    ("boundary", {"mask": "mask"}, {"connectivity": 4}),
    ("landmap", {"map": "mask"}, {"se": "square:3", "step": 8}),
    ("combine", {"a": "f32", "b": "f32"}, {"weight_b": -0.5, "normalize": "range"}),
    ("reconstruct", {"marker": "u8sparse", "mask": "u8"}, {}),
    ("reconstruct", {"marker": "f32", "mask": "f32low"}, {"method": "erosion", "connectivity": 4}),
    ("fill_holes", {"image": "mask"}, {}),
    ("hysteresis", {"image": "f32"}, {"low": 100.0, "high": 240.5, "connectivity": 8}),
    ("h_maxima", {"image": "u16"}, {"h": 9000}),
    ("h_minima", {"image": "f32"}, {"h": 30.5}),
    ("thin", {"image": "mask"}, {}),
    ("skeletonize", {"image": "mask"}, {}),
    ("sobel", {"image": "u8"}, {}),
    ("sobel", {"image": "f32"}, {"output": "direction"}),
    ("canny", {"image": "u8"}, {"sigma": 1.5, "low": 30, "high": 90}),
    ("zero_crossings", {"gradient": "f32", "laplacian": "f32signed"}, {"threshold": {"fraction_of_max": 0.4}}),
    ("threshold", {"image": "f32"}, {"threshold": {"fraction_of_max": 0.7}}),
    ("hysteresis", {"image": "u16"}, {"low": 0.2, "high": 0.9, "relative": True}),
]


def make(kind, shape=(37, 45)):
    if kind == "mask":
        return blobs(shape)
    if kind == "u8sparse":  # below the "u8" noise everywhere: a reconstruction marker
        base = noise(shape, np.uint8)
        return np.where(np.arange(base.size).reshape(shape) % 17 == 0, base, 0).astype(np.uint8)
    if kind == "f32signed":  # both signs, as a Laplacian
        return (noise(shape, np.float32, seed=9) - np.float32(127.5)).astype(np.float32)
    if kind == "f32low":  # below the "f32" noise everywhere: a mask for reconstruction by erosion
        return (noise(shape, np.float32) * np.float32(0.5)).astype(np.float32)
    dtype = {"u8": np.uint8, "u16": np.uint16, "f32": np.float32}[kind]
    return noise(shape, dtype)


def test_every_operator_is_a_function_with_its_schema():
    names = {s for p in mmpipe.plugins() for s in p.operators} - mmpipe.ops._HOST_SOURCES
    assert len(names) >= 30
    assert not hasattr(mmpipe.ops, "given"), "the host's sources are arguments, not functions"
    for name in names:
        function = getattr(mmpipe.ops, name)
        schema = mmpipe.inspect(name)
        sig = inspect.signature(function)
        assert list(sig.parameters)[: len(schema.inputs)] == [p.name for p in schema.inputs]
        assert "threads" in sig.parameters
        assert schema.summary in function.__doc__


def test_help_shows_ports_parameters_ranges_and_units():
    doc = mmpipe.ops.gaussian.__doc__
    for text in ("Inputs", "image : 2-D uint8 or uint16 or float32 array", "sigma : float, default 1.0, in px",
                 "Allowed: 0 < sigma <= 1000", "border : enum, default 'reflect101'", "float64 is read as float32"):
        assert text in doc, text
    sig = inspect.signature(mmpipe.ops.gaussian)
    assert sig.parameters["sigma"].default == 1.0
    assert sig.parameters["sigma"].kind is inspect.Parameter.KEYWORD_ONLY
    # A Python keyword and a parameter named like a port get a trailing `_`.
    assert "lambda_" in inspect.signature(mmpipe.ops.astar).parameters
    assert "path_" in inspect.signature(mmpipe.ops.save_path).parameters


def test_plugins_are_linked_in_and_found_without_environment():
    plugins = {p.name: p for p in mmpipe.plugins()}
    assert {"io", "filters", "morphology", "distance", "pointwise", "segmentation", "planning", "synth"} <= set(plugins)
    assert plugins["morphology"].origin == "<linked morphology>"
    assert "erode" in plugins["morphology"].operators


@pytest.mark.parametrize("op,inputs,params", IMAGE_CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(IMAGE_CASES)])
def test_every_image_operator_equals_the_command_line(op, inputs, params, cli, tmp_path):
    arrays = {port: make(kind) for port, kind in inputs.items()}
    expected = cli_apply(cli, tmp_path, op, arrays, params)
    got = getattr(mmpipe.ops, op)(**arrays, **params)
    if isinstance(got, tuple):
        got = got.image
    assert got.dtype == expected.dtype
    assert got.shape == expected.shape
    assert np.array_equal(got.view(np.uint8), expected.view(np.uint8)), f"{op} differs from the command"


def test_scalar_and_path_outputs_equal_the_command_line(cli, tmp_path):
    ideal, estimate = blobs(seed=1), blobs(seed=2)
    np.save(tmp_path / "a.npy", ideal)
    np.save(tmp_path / "b.npy", estimate)
    out = cli("apply", "delta_p", "--in", f"ideal={tmp_path / 'a.npy'}", "--in", f"estimate={tmp_path / 'b.npy'}",
              "--param", "c=8", "--json")
    assert mmpipe.ops.delta_p(ideal, estimate, c=8.0) == json.loads(out.stdout)["delta_p"]

    free = np.where(blobs((80, 90), seed=5) > 0, 0, 255).astype(np.uint8)
    land = mmpipe.ops.landmap(free)
    np.save(tmp_path / "land.npy", land)
    ys, xs = np.nonzero(land)
    start, goal = [int(xs[0]), int(ys[0])], (int(xs[-1]), int(ys[-1]))
    out = cli("apply", "weighted_planner", "--in", f"landmap={tmp_path / 'land.npy'}",
              "--param", f"start={list(start)}", "--param", f"goal={list(goal)}", "--param", "a=1.0", "--json")
    expected = json.loads(out.stdout)
    got = mmpipe.ops.weighted_planner(land, start=start, goal=goal, a=1.0)
    assert got.reached == expected["reached"]
    assert got.path == expected["path"]
    assert isinstance(got.path["points"], list)


def write_benchmark_files(folder):
    """A tiny Moving AI map and scenario and a ROS occupancy grid."""
    rows = ["..........", "..@@@.....", "..@@@..T..", "..........", "....@@@@..", ".........."]
    (folder / "tiny.map").write_text("type octile\nheight 6\nwidth 10\nmap\n" + "\n".join(rows) + "\n")
    (folder / "tiny.map.scen").write_text(
        "version 1\n0\ttiny.map\t10\t6\t0\t0\t9\t5\t10.24264069\n1\ttiny.map\t10\t6\t1\t5\t8\t0\t8.41421356\n"
    )
    pgm = np.full((6, 10), 254, np.uint8)
    pgm[2:4, 3:6] = 0
    pgm[0, 0] = 205
    (folder / "room.pgm").write_bytes(b"P5\n10 6\n255\n" + pgm.tobytes())
    (folder / "room.yaml").write_text(
        "image: room.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )


def test_sources_writers_and_the_remaining_operators_equal_the_command_line(cli, tmp_path):
    """With IMAGE_CASES and the scalar/path test, every shipped operator is
    compared with the command line on the same input."""
    write_benchmark_files(tmp_path)
    covered = {c[0] for c in IMAGE_CASES} | {"delta_p", "landmap", "weighted_planner"}

    def apply_out(op, ins, params, json_out=False, port="image"):
        return cli_apply(cli, tmp_path, op, ins, params, out_port=port, json_out=json_out)


    # Sources.
    for op, params, port in [
        ("scene", {"width": 50, "height": 40, "seed": 3}, "image"),
        ("room", {"width": 60, "height": 45, "seed": 2}, "image"),
        ("load_map", {"path": str(tmp_path / "tiny.map")}, "map"),
        ("load_occupancy", {"path": str(tmp_path / "room.yaml")}, "map"),
    ]:
        got = getattr(mmpipe.ops, op)(**params)
        got = got[0] if isinstance(got, tuple) else got
        assert same_bits(got, apply_out(op, {}, params, port=port)), op
        covered.add(op)
    np.save(tmp_path / "photo.npy", noise((20, 30), np.uint16))
    assert same_bits(mmpipe.ops.load(path=str(tmp_path / "photo.npy")), apply_out("load", {}, {"path": str(tmp_path / "photo.npy")}))
    covered.add("load")
    scen = {"path": str(tmp_path / "tiny.map.scen"), "index": 1}
    got = mmpipe.ops.scenario(**scen)
    expected = apply_out("scenario", {}, scen, json_out=True)
    assert got.problem == expected["problem"] and got.optimal_length == expected["optimal_length"]
    assert got.problems == expected["problems"]
    covered.add("scenario")

    # Image operators not in IMAGE_CASES.
    grid = mmpipe.ops.load_map(path=str(tmp_path / "tiny.map"))
    land = mmpipe.ops.landmap(grid, se="square:3", step=8)
    quad = {"src": [0, 0, 29, 0, 29, 19, 0, 19], "dst": [2, 1, 27, 3, 25, 18, 1, 16]}
    photo = noise((20, 30), np.uint8)
    assert same_bits(mmpipe.ops.warp_perspective(photo, **quad), apply_out("warp_perspective", {"image": photo}, quad))
    view = {"scale": 0.5, "width": 120, "height": 90}
    assert same_bits(mmpipe.ops.render_3d(land, **view), apply_out("render_3d", {"landmap": land}, view))
    gradient, laplacian = noise((30, 40), np.float32, seed=1), noise((30, 40), np.float32, seed=2) - 127
    symbols = mmpipe.ops.symbol_map(gradient, laplacian, threshold={"fraction_of_max": 0.3})
    assert same_bits(symbols.image, apply_out("symbol_map", {"gradient": gradient, "laplacian": laplacian},
                                         {"threshold": {"fraction_of_max": 0.3}}))
    assert symbols.mgt == apply_out("symbol_map", {"gradient": gradient, "laplacian": laplacian},
                                    {"threshold": {"fraction_of_max": 0.3}}, json_out=True)["mgt"]
    covered |= {"warp_perspective", "render_3d", "symbol_map"}

    # Planners.
    ends = {"start": [0, 0], "goal": [9, 5]}
    got = mmpipe.ops.astar(grid, **ends, **{"lambda_": 0.0})
    expected = apply_out("astar", {"map": grid}, {**ends, "lambda": 0.0}, json_out=True)
    assert got.path == expected["path"] and got.reached == expected["reached"]
    got = mmpipe.ops.hill_climb(land, start=[0, 0])
    assert got == apply_out("hill_climb", {"landmap": land}, {"start": [0, 0]}, json_out=True)["path"]
    covered |= {"astar", "hill_climb"}

    # Operators with scalar or path inputs, and the writers: through a
    # pipeline run by the command, against the same steps from Python.
    np.save(tmp_path / "g.npy", gradient)
    np.save(tmp_path / "l.npy", laplacian)
    np.save(tmp_path / "land.npy", land)
    pipeline = tmp_path / "rest.toml"
    pipeline.write_text(f"""
[pipeline]
name = "the operators apply cannot feed"
output_dir = "{tmp_path / 'cli'}"

[nodes.g]
op = "load"
path = "g.npy"
[nodes.l]
op = "load"
path = "l.npy"
[nodes.symbols]
op = "symbol_map"
inputs = {{ gradient = "g", laplacian = "l" }}
threshold = {{ fraction_of_max = 0.3 }}
[nodes.binary]
op = "binarize_symbols"
inputs = {{ symbols = "symbols.image", mgt = "symbols.mgt" }}
[nodes.save_binary]
op = "save"
inputs = {{ image = "binary" }}
path = "binary.npy"
[nodes.land]
op = "load"
path = "land.npy"
[nodes.plan]
op = "weighted_planner"
inputs = {{ landmap = "land" }}
start = [0, 0]
goal = [9, 5]
[nodes.overlay]
op = "render_path"
inputs = {{ landmap = "land", path = "plan.path" }}
[nodes.save_overlay]
op = "save"
inputs = {{ image = "overlay" }}
path = "overlay.png"
[nodes.save_route]
op = "save_path"
inputs = {{ path = "plan.path" }}
path = "route.json"
""")
    cli("run", pipeline)
    binary = mmpipe.ops.binarize_symbols(symbols.image, symbols.mgt)
    assert same_bits(binary, np.load(tmp_path / "cli" / "binary.npy"))
    plan = mmpipe.ops.weighted_planner(land, start=[0, 0], goal=[9, 5])
    overlay = mmpipe.ops.render_path(land, plan.path)
    mine = tmp_path / "mine"
    mine.mkdir()
    mmpipe.ops.save(overlay, path=str(mine / "overlay.png"))
    mmpipe.ops.save_path(plan.path, path_=str(mine / "route.json"))
    for name in ("overlay.png", "route.json"):
        assert (mine / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    covered |= {"binarize_symbols", "render_path", "save", "save_path"}

    every = {s for p in mmpipe.plugins() for s in p.operators} - mmpipe.ops._HOST_SOURCES
    assert covered >= every, f"not compared with the command line: {sorted(every - covered)}"


def test_value_inputs_are_checked_and_name_their_port():
    symbols = mmpipe.ops.symbol_map(noise((9, 9), np.float32), noise((9, 9), np.float32))
    with pytest.raises(TypeError, match="input `mgt` of binarize_symbols takes a number"):
        mmpipe.ops.binarize_symbols(symbols.image, "high")
    with pytest.raises(TypeError, match="input `path` of render_path takes a path"):
        mmpipe.ops.render_path(noise((9, 9), np.uint8), 3.0)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
def test_the_dtype_matrix(dtype):
    img = noise((33, 41), dtype)
    out = mmpipe.ops.dilate(img, se="square:3")
    expected_dtype = np.float32 if dtype == np.float64 else dtype
    assert out.dtype == expected_dtype
    # float64 is read as float32, rounded to nearest, as the .npy reader does.
    reference = mmpipe.ops.dilate(img.astype(expected_dtype), se="square:3")
    assert np.array_equal(out, reference)


@pytest.mark.parametrize("dtype", [np.int32, np.int8, np.bool_, np.complex64])
def test_other_dtypes_are_a_type_error_naming_the_port(dtype):
    with pytest.raises(TypeError, match="input `image` of erode has dtype"):
        mmpipe.ops.erode(np.zeros((4, 4), dtype))


def test_views_of_any_strides_give_the_contiguous_result():
    base = noise((64, 80), np.uint8)
    for view in (base[::2, ::3], base.T, base[5:40, 7:9], np.asfortranarray(base), base[::-1, ::-1]):
        got = mmpipe.ops.erode(view, se="disk:2")
        assert np.array_equal(got, mmpipe.ops.erode(np.ascontiguousarray(view), se="disk:2"))
    assert not base[::2, ::3].flags.c_contiguous


def test_inputs_are_not_modified_and_outputs_are_fresh_arrays():
    img = noise((20, 20), np.uint8)
    before = img.copy()
    out = mmpipe.ops.invert(img)
    assert np.array_equal(img, before)
    assert out.flags.writeable and not np.shares_memory(out, img)
    out[0, 0] = 1  # writeable, not a view of anything the host keeps


def test_row_contiguous_inputs_are_read_in_place_and_others_copied():
    base = noise((64, 80), np.uint8)
    padded = mmpipe.ops.invert(base)  # an earlier result: rows padded to 128 bytes
    expected = {
        "C order": (base, False),
        "a crop (rows with gaps)": (base[5:40, 7:9], False),
        "an earlier result": (padded, False),
        "a read-only array": (np.frombuffer(base.tobytes(), np.uint8).reshape(64, 80), False),
        "every other column": (base[:, ::2], True),
        "reversed rows": (base[::-1], True),
        "Fortran order": (np.asfortranarray(base), True),
        "float64": (base.astype(np.float64), True),
    }
    for name, (array, copies) in expected.items():
        before = mmpipe._native.input_copies()
        got = mmpipe.ops.erode(array, se="square:3")
        assert (mmpipe._native.input_copies() - before == 1) == copies, name
        assert np.array_equal(got, mmpipe.ops.erode(np.ascontiguousarray(array), se="square:3")), name


def test_other_byte_orders_are_converted():
    img = noise((20, 30), np.uint16)
    swapped = img.astype(">u2")
    assert np.array_equal(mmpipe.ops.erode(swapped, se="disk:1"), mmpipe.ops.erode(img, se="disk:1"))
    f = noise((20, 30), np.float32)
    assert np.array_equal(mmpipe.ops.gaussian(f.astype(">f4"), sigma=1.0), mmpipe.ops.gaussian(f, sigma=1.0))


def test_image_outputs_are_the_hosts_buffers_shown_without_a_copy():
    img = noise((33, 45), np.float32)
    out = mmpipe.ops.gaussian(img, sigma=1.0)
    # The array's base owns the host's buffer; its rows keep the host's
    # 64-byte padding (45 float32 = 180 bytes -> a 192-byte stride).
    assert type(out.base).__name__ == "HostBuffer"
    assert out.strides == (192, 4) and out.shape == (33, 45)
    again = mmpipe.ops.gaussian(img, sigma=1.0)
    out[:] = -1.0  # the array owns its buffer alone: later calls are unaffected
    assert np.array_equal(mmpipe.ops.gaussian(img, sigma=1.0), again)
    del out
    assert np.array_equal(mmpipe.ops.gaussian(img, sigma=1.0), again), "a freed buffer is reused cleanly"


def test_shape_and_missing_port_errors():
    with pytest.raises(ValueError, match="must be a 2-D array"):
        mmpipe.ops.erode(np.zeros((3, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="must be a 2-D array"):
        mmpipe.ops.erode(np.zeros(5, np.uint8))
    with pytest.raises(TypeError, match="must be a numpy array"):
        mmpipe.ops.erode([[1, 2], [3, 4]])
    with pytest.raises(TypeError, match="missing a required argument: 'estimate'"):
        mmpipe.ops.delta_p(blobs())
    with pytest.raises(TypeError, match="unexpected keyword argument 'sigmaa'"):
        mmpipe.ops.gaussian(noise((5, 5), np.uint8), sigmaa=2)
    with pytest.raises(TypeError, match="accepts"):
        mmpipe.ops.landmap(noise((5, 5), np.float32))


def test_a_refused_parameter_is_a_pipeline_error_with_its_problems():
    with pytest.raises(mmpipe.PipelineError) as info:
        mmpipe.ops.erode(noise((9, 9), np.uint8), se="square:4")
    error = info.value
    assert "SE width must be odd" in str(error)
    (problem,) = error.problems
    assert problem.code == "mmpipe::bad_se"
    assert problem.location.startswith("erode(se=...):1:")
    with pytest.raises(mmpipe.PipelineError, match="sigma"):
        mmpipe.ops.gaussian(noise((9, 9), np.uint8), sigma=-1.0)


def test_an_operator_failure_names_the_node():
    with pytest.raises(mmpipe.OperatorError) as info:
        mmpipe.ops.delta_p(blobs((10, 10)), blobs((12, 10)))
    assert info.value.node == "delta_p"
    assert "same size" in str(info.value)
    # Errors cross process boundaries (dask workers) intact.
    again = pickle.loads(pickle.dumps(info.value))
    assert type(again) is mmpipe.OperatorError and again.node == "delta_p"
    assert type(again).__module__ == "mmpipe"


def test_a_panicking_plugin_is_an_exception_and_a_foreign_abi_is_refused(test_plugins):
    errors = mmpipe.load_plugins(test_plugins)
    try:
        assert any("built for plugin ABI 2.0" in e for e in errors), errors
        with pytest.raises(mmpipe.OperatorError, match="deliberate test panic") as info:
            mmpipe.ops.explode(noise((40, 40), np.uint8))
        assert info.value.kind == "panicked"
        with pytest.raises(mmpipe.OperatorError, match="deliberate test panic in run"):
            mmpipe.ops.panic_now(noise((4, 4), np.uint8))
        # The interpreter and the host go on.
        assert mmpipe.ops.brighten(np.zeros((2, 2), np.uint8)).dtype == np.uint8
        assert mmpipe.ops.erode(noise((8, 8), np.uint8)).shape == (8, 8)
    finally:
        mmpipe.load_plugins()
    assert not hasattr(mmpipe.ops, "explode")


def test_threads_per_call_and_module_setting_give_the_same_bits():
    img = noise((300, 257), np.float32)
    one = mmpipe.ops.gaussian(img, sigma=3.0, threads=1)
    two = mmpipe.ops.gaussian(img, sigma=3.0, threads=2)
    assert np.array_equal(one, two)
    mmpipe.set_threads(1)
    try:
        assert mmpipe.threads() == 1
        assert np.array_equal(mmpipe.ops.gaussian(img, sigma=3.0), one)
    finally:
        mmpipe.set_threads(None)
    with pytest.raises(ValueError):
        mmpipe.set_threads(0)


def test_sources_and_writers_work_from_python(tmp_path):
    scene = mmpipe.ops.scene(width=64, height=48, seed=2)
    assert scene.image.shape == (48, 64) and scene.ideal.dtype == np.uint8
    path = tmp_path / "scene.png"
    assert mmpipe.ops.save(scene.image, path=str(path)) is None
    assert np.array_equal(mmpipe.ops.load(path=str(path)), scene.image)
