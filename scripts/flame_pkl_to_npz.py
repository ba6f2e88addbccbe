#!/usr/bin/env python3
"""Convert an official FLAME model pickle to the .npz that hc-optim's FlameModel::load_npz reads.

Usage:
    python3 scripts/flame_pkl_to_npz.py generic_model.pkl flame2020.npz
    python3 scripts/flame_pkl_to_npz.py generic_model.pkl flame2020.npz \
        --landmarks landmark_embedding.npy      # or flame_static_embedding.pkl

Needs python3 + numpy; scipy only if the pickle's J_regressor is scipy-sparse (it is in
the official files, and unpickling it needs scipy importable anyway).

The official pickle (Python 2, latin1) stores some arrays as chumpy objects. chumpy is not
needed: the pickle is read with an Unpickler whose find_class maps every `chumpy.*` class
to a small stand-in that just keeps the pickled state; the array is then recovered by
duck-typing (`.r` if present, else the `x` entry of the state, else np.asarray). If chumpy
*is* installed it is not imported either way.

Output keys (float64 / int64; see crates/hc-optim/src/head/flame.rs):
    v_template [V,3], shapedirs [V,3,N], posedirs [V,3,36], J_regressor [5,V] (dense),
    weights [V,5], kintree_table [2,5], f [F,3],
    and, with --landmarks, lmk_faces_idx [L], lmk_bary_coords [L,3].
"""
import argparse
import pickle
import sys

import numpy as np


class _ChumpyStandIn:
    """Receives a chumpy object's pickled state without importing chumpy."""

    def __init__(self, *args, **kwargs):
        self.state = None

    def __setstate__(self, state):
        self.state = state


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.split(".")[0] == "chumpy":
            return _ChumpyStandIn
        return super().find_class(module, name)


def to_array(value, key):
    """A dense numpy array from a numpy array, scipy sparse matrix or chumpy (stand-in)."""
    if hasattr(value, "toarray"):  # scipy.sparse
        return np.asarray(value.toarray())
    if hasattr(value, "r"):  # a real chumpy object
        return np.asarray(value.r)
    if isinstance(value, _ChumpyStandIn):
        state = value.state
        if isinstance(state, tuple) and state and isinstance(state[0], dict):  # (dict, slots)
            state = state[0]
        if isinstance(state, dict) and "x" in state:  # chumpy.Ch keeps its value in `x`
            return to_array(state["x"], key)
        raise SystemExit(f"{key}: cannot recover the array from a chumpy object ({type(state)})")
    return np.asarray(value)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("pickle", help="FLAME model pickle (generic_model.pkl, flame2023.pkl, ...)")
    ap.add_argument("output", help="output .npz")
    ap.add_argument("--landmarks", help="landmark_embedding.npy (its static_* keys) or flame_static_embedding.pkl")
    args = ap.parse_args(argv)

    with open(args.pickle, "rb") as fh:
        model = _Unpickler(fh, encoding="latin1").load()

    out = {}
    for key in ["v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f", "kintree_table"]:
        if key not in model:
            raise SystemExit(f"{args.pickle}: missing key {key}")
        out[key] = to_array(model[key], key)
    for key in ["v_template", "shapedirs", "posedirs", "J_regressor", "weights"]:
        out[key] = out[key].astype(np.float64)
    # kintree_table's root parent is 4294967295 in the uint32 pickles: store it as -1.
    kt = out["kintree_table"].astype(np.int64)
    kt[kt >= kt.shape[1]] = -1
    out["kintree_table"] = kt
    out["f"] = out["f"].astype(np.int64)

    if args.landmarks:
        if args.landmarks.endswith(".pkl"):  # flame_static_embedding.pkl
            with open(args.landmarks, "rb") as fh:
                emb = _Unpickler(fh, encoding="latin1").load()
        else:  # landmark_embedding.npy (a pickled dict inside a 0-d object array)
            emb = np.load(args.landmarks, allow_pickle=True, encoding="latin1").item()
        out["lmk_faces_idx"] = np.asarray(emb["static_lmk_faces_idx"] if "static_lmk_faces_idx" in emb else emb["lmk_face_idx"]).astype(np.int64)
        out["lmk_bary_coords"] = np.asarray(emb["static_lmk_bary_coords"] if "static_lmk_bary_coords" in emb else emb["lmk_b_coords"]).astype(np.float64)

    v = out["v_template"].shape[0]
    j = out["kintree_table"].shape[1]
    expect = {"v_template": (v, 3), "J_regressor": (j, v), "weights": (v, j), "posedirs": (v, 3, 9 * (j - 1))}
    for key, shape in expect.items():
        if out[key].shape != shape:
            raise SystemExit(f"{key}: shape {out[key].shape}, expected {shape}")
    np.savez(args.output, **out)
    print(f"wrote {args.output}: " + ", ".join(f"{k} {out[k].shape}" for k in out))


if __name__ == "__main__":
    sys.exit(main())
