"""The round's matrix products timed by numpy's BLAS (OpenBLAS in numpy's wheels), one
thread: the floor of the best BLAS on the machine, beside the crate's own.

Reads {"batch": B, "reps": R, "products": [[kind, outputs, inputs], ...]} on stdin (kind
"fwd": W x, "dW": dz x^T, "dX": W^T dz, as maddpg_experiments::speed::Product says) and
prints {"library": ..., "seconds": [...]}: per product the mean of R calls after R/10 + 1
to warm up, as speed::time_product times the crate's. Set OPENBLAS_NUM_THREADS=1 (and the
OMP/MKL equivalents) before starting it: speed::BlasFloor does.
"""

import json
import sys
import time

import numpy as np


def library():
    try:
        blas = np.__config__.CONFIG["Build Dependencies"]["blas"]
        return f"{blas['name']} {blas['version']} (numpy {np.__version__})"
    except (AttributeError, KeyError, TypeError):
        return f"numpy {np.__version__}'s BLAS"


def main():
    req = json.load(sys.stdin)
    batch, reps = req["batch"], max(1, req["reps"])
    rng = np.random.default_rng(1)

    def mat(rows, cols):
        # Column-major, as the crate's matrices are.
        return np.asfortranarray(rng.uniform(-1.0, 1.0, (rows, cols)).astype(np.float32))

    seconds = []
    for kind, m, k in req["products"]:
        w, x, dz = mat(m, k), mat(k, batch), mat(m, batch)
        if kind == "fwd":
            a, b, out = w, x, np.empty((m, batch), np.float32, order="F")
        elif kind == "dW":
            a, b, out = dz, x.T, np.empty((m, k), np.float32, order="F")
        elif kind == "dX":
            a, b, out = w.T, dz, np.empty((k, batch), np.float32, order="F")
        else:
            sys.exit(f"unknown product kind {kind!r}")
        for _ in range(reps // 10 + 1):
            np.matmul(a, b, out=out)
        start = time.perf_counter()
        for _ in range(reps):
            np.matmul(a, b, out=out)
        seconds.append((time.perf_counter() - start) / reps)
    print(json.dumps({"library": library(), "seconds": seconds}))


if __name__ == "__main__":
    main()
