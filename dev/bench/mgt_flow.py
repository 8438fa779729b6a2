"""The MGT flow of pipelines/mgt.toml written plainly with OpenCV + NumPy,
timed beside `mmpipe run` on the same images (see mgt-flow.sh).

Table 4: Gaussian sigma = 1 (truncate 3, reflect101) as float32, 3x3
dilation and erosion, gradient and Laplacian, symbol map at each fraction
of max rho, binarization by rule "edges", delta_p (p = 2, c = 5) against the
boundary of the ideal, argmin, the chosen segmentation written as PNG.
"""
import json
import sys
import time

import cv2
import numpy as np


def delta_p(a, g, p=2.0, c=5.0):
    def w(mask):
        if not mask.any():
            return np.full(mask.shape, c)
        # Distance to the nearest true pixel: OpenCV measures to zero pixels.
        d = cv2.distanceTransform(np.where(mask, 0, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        return np.minimum(d, c)
    diff = np.abs(w(a) - w(g)) ** p
    return float(diff.mean() ** (1.0 / p))


def flow(image_path, ideal_path, out_path, fractions):
    img = cv2.imread(image_path, cv2.IMREAD_GRAYSCALE).astype(np.float32)
    ideal = cv2.imread(ideal_path, cv2.IMREAD_GRAYSCALE) > 0
    smooth = cv2.GaussianBlur(img, (7, 7), 1.0, borderType=cv2.BORDER_REFLECT_101)
    k = np.ones((3, 3), np.uint8)
    dil = cv2.dilate(smooth, k)
    ero = cv2.erode(smooth, k)
    rho = 0.5 * (dil - ero)
    lap = 0.5 * (dil + ero) - smooth
    boundary = ideal & ~(cv2.erode(ideal.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=1) > 0)
    best = None
    rmax = float(rho.max())
    for f in fractions:
        mgt = f * rmax
        sym = np.where(rho < mgt, 128, np.where(lap >= 0, 255, 0)).astype(np.uint8)
        binary = sym != 128
        d = delta_p(boundary, binary)
        if best is None or d < best[0]:
            best = (d, f, binary)
    cv2.imwrite(out_path, best[2].astype(np.uint8) * 255)
    return best[1]


def main():
    image, ideal, out, threads, repeats = sys.argv[1:6]
    cv2.setNumThreads(int(threads))
    fractions = [0.95, 0.9, 0.85, 0.8, 0.75]
    times = []
    for _ in range(int(repeats)):
        t = time.perf_counter()
        chosen = flow(image, ideal, out, fractions)
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    print(json.dumps({"median_ms": times[len(times) // 2], "chosen": chosen}))


if __name__ == "__main__":
    main()
