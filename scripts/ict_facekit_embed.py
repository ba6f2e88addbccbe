#!/usr/bin/env python3
"""Writes the ICT Face Model subset that headcraft embeds as its default head.

usage: ict_facekit_embed.py ICT_FACEKIT.npz OUT.npz [--identity-modes K]

Input: the ICT-FaceKit archive (`ict_facekit.npz`: neutral, identity_deltas, expression_deltas,
... in centimetres; see its README). Output: the same keys, restricted to what a registration
template needs, and made small enough to ship in the repository:

- the parts the template uses: skin (M_Face, M_BackHead), inner mouth (M_GumsTongue,
  M_Teeth) and eyes (M_Sclera*, M_Iris*); lashes, lacrimal fluid and the eye blend /
  occlusion shells are dropped with their vertices (they are transparent in ICT's renders);
- the first K identity modes (principal components, strongest first; default 50) and all
  expression blendshapes;
- every delta array stored as int16 with one float32 scale per mode
  (`<key>_scale[k] * int16 = centimetres`; at most 2.1e-5 cm from the float32 original).

Needs numpy. The output is deterministic for a given input.
"""
import argparse

import numpy as np

KEEP = ["M_Face", "M_BackHead", "M_GumsTongue", "M_Teeth",
        "M_ScleraLeft", "M_IrisLeft", "M_ScleraRight", "M_IrisRight"]


def quantise(deltas):
    """int16 values and per-mode scales with values * scale ≈ deltas."""
    peak = np.abs(deltas).reshape(len(deltas), -1).max(axis=1)
    scale = np.where(peak > 0, peak / 32767.0, 1.0).astype(np.float32)
    q = np.round(deltas / scale[:, None, None]).astype(np.int16)
    return q, scale


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("--identity-modes", type=int, default=50)
    a = ap.parse_args()
    d = np.load(a.src)
    names = [str(n) for n in d["material_names"]]
    keep_mat = [names.index(n) for n in KEEP]
    faces = np.isin(d["face_material"], keep_mat)
    fv, fu = d["face_vertices"][faces], d["face_uvs"][faces]
    used = np.unique(fv[fv >= 0])
    remap = np.full(len(d["neutral"]), -1, np.int64)
    remap[used] = np.arange(len(used))
    used_uv = np.unique(fu[fu >= 0])
    remap_uv = np.full(len(d["uv"]), -1, np.int64)
    remap_uv[used_uv] = np.arange(len(used_uv))
    fv = np.where(fv >= 0, remap[np.maximum(fv, 0)], -1).astype(np.int32)
    fu = np.where(fu >= 0, remap_uv[np.maximum(fu, 0)], -1).astype(np.int32)
    old_mat = d["face_material"][faces]
    mat = np.array([KEEP.index(names[m]) for m in old_mat], np.int8)

    def subset(idx):
        idx = idx[np.isin(idx, used)]
        return remap[idx].astype(np.int32)

    idq, ids = quantise(d["identity_deltas"][: a.identity_modes][:, used])
    exq, exs = quantise(d["expression_deltas"][:, used])
    landmarks = d["landmarks68"]
    assert np.isin(landmarks, used).all(), "every landmark vertex must be kept"
    np.savez_compressed(
        a.out,
        neutral=d["neutral"][used].astype(np.float32),
        uv=d["uv"][used_uv].astype(np.float32),
        face_vertices=fv, face_uvs=fu, face_material=mat,
        material_names=np.asarray(KEEP),
        identity_deltas=idq, identity_deltas_scale=ids,
        expression_deltas=exq, expression_deltas_scale=exs,
        expression_names=d["expression_names"],
        landmarks68=remap[landmarks].astype(np.int32),
        fitting_vertices=subset(d["fitting_vertices"]),
        rigid_vertices=subset(d["rigid_vertices"]),
    )
    print(a.out, len(used), "vertices", len(fv), "faces", idq.shape[0], "identity modes")


if __name__ == "__main__":
    main()
