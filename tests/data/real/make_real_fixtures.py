#!/usr/bin/python3
"""Generates the real-data fixtures of the data module (tests/data/real/).

Each fixture reproduces the exact key names, dtypes and quirks of one preprocessed GraphCMR/SPIN dataset file
(../../../../shared/reference/graphcmr-conventions.md §1) at a tiny size, together with estimator outputs in
GraphCMR's and SPIN's names, a body model in the SMPL .npz layout (§4) and a Fortran-ordered
J_regressor_h36m.npy. The expected per-sample losses are computed here, independently of the C++ code:
linear blend skinning, Procrustes, MPJPE / REC / shape error, and the predicted silhouettes (an integer
re-implementation of GraphCMR's renderer coverage rule in the 224 crop, uncropped with GraphCMR's imutils
transform and PIL's nearest-neighbour rule) are all written in numpy below and saved in expected_losses.csv /
expected_mask_summary.csv.

Run with Debian's numpy (no other package):   /usr/bin/python3 tests/data/real/make_real_fixtures.py
Deterministic: the same numpy gives the same files (seeded; PNGs are written by a minimal zlib writer).
"""

import os
import shutil
import struct
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RNG = np.random.default_rng(20200920)
N = 24          # samples per dataset
CROP = 224      # GraphCMR's crop side
FOCAL = 5000.0  # GraphCMR's render focal length, crop pixels
IMG_W, IMG_H = 64, 48

# ------------------------------------------------------------------------------------------------------------
# Joint orders (conventions §1, §4, §5).
SMPL_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
H36M_TO_GT24 = [14, 3, 4, 5, 2, 1, 0, 16, 12, 17, 18, 9, 10, 11, 8, 7, 6]
H36M_TO_J14 = [6, 5, 4, 1, 2, 3, 16, 15, 14, 11, 12, 13, 8, 10]
J24_TO_J14 = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 18]
# SMPL joint closest to each H36M joint (for building the fixture's H36M regressor).
H36M_FROM_SMPL = [0, 1, 4, 7, 2, 5, 8, 6, 12, 15, 15, 16, 18, 20, 17, 19, 21]

# Rest skeleton in the model frame (metres, y up, facing +z, the body's left towards +x).
SKELETON = np.array([
    [0.00, 0.00, 0.00], [0.09, -0.08, 0.00], [-0.09, -0.08, 0.00], [0.00, 0.10, -0.01],
    [0.10, -0.45, 0.01], [-0.10, -0.45, 0.01], [0.00, 0.22, 0.00], [0.10, -0.85, -0.01],
    [-0.10, -0.85, -0.01], [0.00, 0.30, 0.00], [0.11, -0.90, 0.10], [-0.11, -0.90, 0.10],
    [0.00, 0.48, 0.00], [0.07, 0.42, 0.00], [-0.07, 0.42, 0.00], [0.00, 0.60, 0.02],
    [0.17, 0.43, 0.00], [-0.17, 0.43, 0.00], [0.42, 0.43, 0.00], [-0.42, 0.43, 0.00],
    [0.66, 0.43, 0.00], [-0.66, 0.43, 0.00], [0.74, 0.43, 0.00], [-0.74, 0.43, 0.00]])
BONE_RADIUS = {3: 0.16, 6: 0.17, 9: 0.16, 1: 0.10, 2: 0.10, 4: 0.09, 5: 0.09, 12: 0.07, 15: 0.11, 13: 0.07,
               14: 0.07}


# ------------------------------------------------------------------------------------------------------------
# Minimal PNG writer (8-bit grayscale or RGB, no filtering), deterministic.
def write_png(path, img):
    img = np.ascontiguousarray(img, dtype=np.uint8)
    h, w = img.shape[:2]
    color_type = 0 if img.ndim == 2 else 2
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, color_type, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(png)


# ------------------------------------------------------------------------------------------------------------
# The fixture body model: one bipyramid per bone (tips at the two joints, a ring of 3 vertices at the middle).
def make_mesh():
    verts, faces, owners = [], [], []  # owners: (joint a, joint b, kind) per vertex
    for k in range(1, 24):
        p = SMPL_PARENTS[k]
        a, b = SKELETON[p], SKELETON[k]
        d = (b - a) / np.linalg.norm(b - a)
        helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(d, helper)
        u /= np.linalg.norm(u)
        v = np.cross(d, u)
        r = BONE_RADIUS.get(k, 0.065)
        base = len(verts)
        verts.append(a)
        owners.append((p, p, 0))
        verts.append(b)
        owners.append((k, k, 1))
        mid = 0.5 * (a + b)
        for i in range(3):
            ang = 2.0 * np.pi * i / 3.0 + 0.3 * k
            verts.append(mid + r * (np.cos(ang) * u + np.sin(ang) * v))
            owners.append((p, k, 2))
        for i in range(3):
            r0, r1 = base + 2 + i, base + 2 + (i + 1) % 3
            faces.append([base, r0, r1])      # counter-clockwise seen from outside (not relied upon)
            faces.append([base + 1, r1, r0])
    return np.array(verts), np.array(faces), owners


def make_body_models():
    v_template, faces, owners = make_mesh()
    V = v_template.shape[0]
    # Skinning weights: mostly the two joints of the bone, a little on a third joint; rows sum to 1.
    weights = np.zeros((V, 24))
    for i, (a, b, kind) in enumerate(owners):
        if kind == 0:
            weights[i, a] += 0.85
        elif kind == 1:
            weights[i, b] += 0.6
            weights[i, SMPL_PARENTS[b]] += 0.25
        else:
            t = RNG.uniform(0.3, 0.7)
            weights[i, a] += 0.85 * t
            weights[i, b] += 0.85 * (1.0 - t)
        weights[i, RNG.integers(0, 24)] += 0.15
    weights /= weights.sum(axis=1, keepdims=True)
    # Kinematic regressor: each joint = mean of the bone tips sitting on it (plus a ring vertex for variety).
    j_regressor = np.zeros((24, V))
    for i, (a, b, kind) in enumerate(owners):
        if kind == 0:
            j_regressor[a, i] += 1.0
        elif kind == 1:
            j_regressor[b, i] += 1.0
    j_regressor /= j_regressor.sum(axis=1, keepdims=True)
    # H36M regressor: convex combinations of the tips of the nearest SMPL joint and two random vertices.
    j_h36m = np.zeros((17, V))
    for j, s in enumerate(H36M_FROM_SMPL):
        tips = np.nonzero(j_regressor[s] > 0)[0]
        j_h36m[j, tips] = RNG.uniform(0.5, 1.0, size=tips.size)
        extra = RNG.choice(V, size=2, replace=False)
        j_h36m[j, extra] += RNG.uniform(0.02, 0.08, size=2)
        j_h36m[j] /= j_h36m[j].sum()
    # Shape blend shapes (V,3,10): beta 0 = height, beta 1 = girth, the rest smooth random.
    B = 10
    shapedirs = np.zeros((V, 3, B))
    shapedirs[:, 1, 0] = 0.04 * v_template[:, 1]
    shapedirs[:, 0, 1] = 0.05 * v_template[:, 0]
    shapedirs[:, 2, 1] = 0.05 * v_template[:, 2]
    shapedirs[:, :, 2:] = 0.006 * RNG.standard_normal((V, 3, B - 2))
    # Pose blend shapes (V,3,207), NONZERO; quantised to multiples of 2^-12 and 70 % zeros to stay small.
    posedirs = np.round(RNG.standard_normal((V, 3, 207)) * 8.0) / 4096.0
    posedirs[RNG.random((V, 3, 207)) < 0.7] = 0.0
    posedirs = posedirs.astype(np.float32)
    return dict(v_template=v_template, faces=faces, weights=weights, j_regressor=j_regressor, j_h36m=j_h36m,
                shapedirs=shapedirs, posedirs=posedirs)


def gendered(model, factor, seed_offset):
    rng = np.random.default_rng(1000 + seed_offset)
    m = dict(model)
    m["v_template"] = model["v_template"] * factor
    m["shapedirs"] = model["shapedirs"] + 0.002 * rng.standard_normal(model["shapedirs"].shape)
    m["posedirs"] = np.zeros_like(model["posedirs"])  # the gendered files omit posedirs (optional key)
    return m


def save_smpl_npz(path, m, kintree_dtype, root_sentinel, with_posedirs, compressed):
    kintree = np.array([[root_sentinel] + SMPL_PARENTS[1:], list(range(24))]).astype(kintree_dtype)
    arrays = {
        # Key order and dtypes as a pkl -> npz conversion of SMPL gives them (float64, uint32 faces), plus two
        # keys posewatch must ignore ('J' and the 0-d string 'bs_style').
        "J_regressor": m["j_regressor"],
        "f": m["faces"].astype(np.uint32),
        "kintree_table": kintree,
        "J": m["j_regressor"] @ m["v_template"],
        "weights": m["weights"],
        "v_template": m["v_template"],
        "shapedirs": m["shapedirs"],
        "bs_style": np.array("lbs"),
    }
    if with_posedirs:
        arrays["posedirs"] = m["posedirs"]
    (np.savez_compressed if compressed else np.savez)(path, **arrays)


# ------------------------------------------------------------------------------------------------------------
# Linear blend skinning (conventions §4), float64.
def rodrigues(aa):
    aa = np.asarray(aa, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((aa.shape[0], 3, 3))
    for i, w in enumerate(aa):
        th = np.linalg.norm(w)
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        if th < 1e-12:
            out[i] = np.eye(3) + K
        else:
            out[i] = np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * (K @ K)
    return out


def lbs(m, rotations, betas):
    V = m["v_template"].shape[0]
    betas = np.asarray(betas, dtype=np.float64)
    v_shaped = m["v_template"] + m["shapedirs"][:, :, :betas.size] @ betas
    J = m["j_regressor"] @ v_shaped
    feat = (rotations[1:] - np.eye(3)).reshape(-1)
    v_posed = v_shaped + m["posedirs"].astype(np.float64).reshape(V * 3, 207).dot(feat).reshape(V, 3)
    world = np.zeros((24, 4, 4))
    for k in range(24):
        local = np.eye(4)
        local[:3, :3] = rotations[k]
        local[:3, 3] = J[k] if k == 0 else J[k] - J[SMPL_PARENTS[k]]
        world[k] = local if k == 0 else world[SMPL_PARENTS[k]] @ local
    A = world.copy()
    for k in range(24):
        A[k, :3, 3] = world[k, :3, 3] - world[k, :3, :3] @ J[k]
    T = np.einsum("vk,kij->vij", m["weights"], A)
    return np.einsum("vij,vj->vi", T[:, :3, :3], v_posed) + T[:, :3, 3]


# ------------------------------------------------------------------------------------------------------------
# Losses (conventions §5), float64.
def procrustes_align(P, G):
    mp, mg = P.mean(axis=0), G.mean(axis=0)
    X, Y = (P - mp).T, (G - mg).T
    K = X @ Y.T
    U, _, Vt = np.linalg.svd(K)
    Z = np.eye(3)
    Z[2, 2] = np.sign(np.linalg.det(U @ Vt))
    R = Vt.T @ Z @ U.T
    s = np.trace(R @ K) / np.sum(X ** 2)
    t = mg - s * R @ mp
    return (s * R @ P.T).T + t


def joint_losses(pred_vertices, j_h36m, gt24):
    """pred_vertices (V,3); gt24 (24,4) pelvis-centred with confidence. Returns (mpjpe_mm, rec_mm)."""
    j17 = j_h36m @ pred_vertices.astype(np.float64)
    pred14 = j17[H36M_TO_J14] - j17[0]
    gt14 = gt24[J24_TO_J14, :3].astype(np.float64)
    used = gt24[J24_TO_J14, 3] > 0
    if used.sum() == 0:
        return np.nan, np.nan
    P, G = pred14[used], gt14[used]
    mpjpe = 1000.0 * np.mean(np.linalg.norm(P - G, axis=1))
    rec = np.nan if used.sum() < 3 else 1000.0 * np.mean(np.linalg.norm(procrustes_align(P, G) - G, axis=1))
    return mpjpe, rec


def gt24_from_mesh(j_h36m, gt_vertices):
    """SPIN's 3DPW protocol: GT joints = J_regressor_h36m * GT mesh, pelvis-centred, confidence 1."""
    j17 = j_h36m @ gt_vertices
    gt = np.zeros((24, 4))
    gt[H36M_TO_GT24, :3] = j17 - j17[0]
    gt[H36M_TO_GT24, 3] = 1.0
    return gt


def shape_error_mm(pred_vertices, gt_vertices):
    return 1000.0 * np.mean(np.linalg.norm(pred_vertices.astype(np.float64) - gt_vertices, axis=1))


# ------------------------------------------------------------------------------------------------------------
# GraphCMR's silhouette in the crop: perspective camera f = 5000, principal point (112, 112), R = I,
# t = (tx, ty, 2f/(224 s)); pixel (r, c) is covered iff (c + 0.5, r + 0.5) lies inside or on a projected
# triangle, both windings; depths outside (0.1, 100) m are clipped. Vertices are snapped to 1/256 px and the
# inside test uses exact integer edge functions.
def render_silhouette(vertices, faces, cam):
    s, tx, ty = [float(c) for c in cam]
    mask = np.zeros((CROP, CROP), dtype=np.uint8)
    if not np.all(np.isfinite([s, tx, ty])) or s <= 0.0:
        return mask
    tz = 2.0 * FOCAL / (CROP * s)
    X = vertices.astype(np.float32).astype(np.float64)
    xc, yc, zc = X[:, 0] + tx, X[:, 1] + ty, X[:, 2] + tz
    iz = 1.0 / zc
    x = FOCAL * xc * iz + 0.5 * CROP
    y = FOCAL * yc * iz + 0.5 * CROP
    inside_depth = (zc > 0.1) & (zc < 100.0)
    if not inside_depth.any():
        return mask
    assert inside_depth.all(), "fixture cameras must keep a mesh entirely inside or outside the depth range"
    fx = np.round(x * 256.0).astype(np.int64)  # numpy rounds half to even, like the C++ snapping
    fy = np.round(y * 256.0).astype(np.int64)
    cols = np.arange(CROP, dtype=np.int64) * 256 + 128
    for f in faces:
        x0, x1, x2 = fx[f]
        y0, y1, y2 = fy[f]
        area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if area == 0:
            continue
        if area < 0:
            x1, x2, y1, y2 = x2, x1, y2, y1
        c_lo, c_hi = max(0, (min(x0, x1, x2) - 128 + 255) // 256), min(CROP - 1, (max(x0, x1, x2) - 128) // 256)
        r_lo, r_hi = max(0, (min(y0, y1, y2) - 128 + 255) // 256), min(CROP - 1, (max(y0, y1, y2) - 128) // 256)
        if c_lo > c_hi or r_lo > r_hi:
            continue
        px = cols[c_lo:c_hi + 1][None, :]
        py = cols[r_lo:r_hi + 1][:, None]
        e0 = (x2 - x1) * (py - y1) - (y2 - y1) * (px - x1)
        e1 = (x0 - x2) * (py - y2) - (y0 - y2) * (px - x2)
        e2 = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)
        cover = (e0 >= 0) & (e1 >= 0) & (e2 >= 0)
        mask[r_lo:r_hi + 1, c_lo:c_hi + 1][cover] = 255
    return mask


def graphcmr_transform(pt, center, scale, res, invert):
    """utils/imutils.py `get_transform` + `transform` (rotation 0)."""
    h = 200.0 * scale
    t = np.zeros((3, 3))
    t[0, 0] = float(res) / h
    t[1, 1] = float(res) / h
    t[0, 2] = res * (-float(center[0]) / h + 0.5)
    t[1, 2] = res * (-float(center[1]) / h + 0.5)
    t[2, 2] = 1.0
    if invert:
        t = np.linalg.inv(t)
    new_pt = np.array([pt[0] - 1, pt[1] - 1, 1.0]).T
    new_pt = np.dot(t, new_pt)
    return new_pt[:2].astype(int) + 1


def pil_nearest_indices(src, dst):
    """Source index of each destination pixel in PIL's nearest-neighbour resize (float64 accumulation)."""
    a = float(src) / float(dst)
    out, xx = [], 0.5 * a
    for _ in range(dst):
        out.append(min(int(xx), src - 1))
        xx += a
    return np.array(out, dtype=np.int64)


def uncrop(mask, center, scale, orig_shape):
    """GraphCMR's utils/imutils.py `uncrop` of a crop mask to the original image, nearest neighbour."""
    res = mask.shape[0]
    ul = np.array(graphcmr_transform([1, 1], center, scale, res, invert=1)) - 1
    br = np.array(graphcmr_transform([res + 1, res + 1], center, scale, res, invert=1)) - 1
    crop_h, crop_w = br[1] - ul[1], br[0] - ul[0]
    new_img = np.zeros(orig_shape, dtype=np.uint8)
    if crop_h <= 0 or crop_w <= 0:
        return new_img
    new_x = max(0, -ul[0]), min(br[0], orig_shape[1]) - ul[0]
    new_y = max(0, -ul[1]), min(br[1], orig_shape[0]) - ul[1]
    old_x = max(0, ul[0]), min(orig_shape[1], br[0])
    old_y = max(0, ul[1]), min(orig_shape[0], br[1])
    resized = mask[pil_nearest_indices(res, crop_h)][:, pil_nearest_indices(res, crop_w)]
    if old_x[0] < old_x[1] and old_y[0] < old_y[1]:
        new_img[old_y[0]:old_y[1], old_x[0]:old_x[1]] = resized[new_y[0]:new_y[1], new_x[0]:new_x[1]]
    return new_img


def mask_iou(pred, gt):
    p, g = pred > 0, gt > 0
    union = np.sum(p | g)
    return np.nan if union == 0 else np.sum(p & g) / union


# ------------------------------------------------------------------------------------------------------------
# Samples.
def rot_x_pi_then_yaw(yaw):
    """Global orientation (axis-angle) of an upright person seen by the camera (y down): Rx(pi) @ Ry(yaw)."""
    Rx = np.diag([1.0, -1.0, -1.0])
    c, s = np.cos(yaw), np.sin(yaw)
    Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    R = Rx @ Ry
    th = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    if th > np.pi - 1e-6:  # rotation by pi: axis from the symmetric part
        B = 0.5 * (R + np.eye(3))
        axis = B[:, np.argmax(np.diag(B))]
        return np.pi * axis / np.linalg.norm(axis)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return th / (2 * np.sin(th)) * w


def make_samples(model, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        pose = np.zeros(72)
        pose[:3] = rot_x_pi_then_yaw(rng.uniform(-0.6, 0.6))
        pose[3:] = 0.25 * rng.standard_normal(69)
        betas = rng.standard_normal(10) * 0.8
        cam = np.array([rng.uniform(0.85, 1.0), rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)])
        center = np.array([rng.uniform(28, 36), rng.uniform(20, 28)])
        scale = rng.uniform(0.19, 0.23)
        # The estimator: noisier parameters for some samples so the losses spread.
        level = rng.uniform(0.02, 0.35)
        pred_pose = pose + level * rng.standard_normal(72) * np.r_[0.3, 0.3, 0.3, np.ones(69)]
        pred_betas = betas + level * rng.standard_normal(10)
        pred_cam = cam + level * np.array([0.15, 0.05, 0.05]) * rng.standard_normal(3)
        gt_vertices = lbs(model, rodrigues(pose), betas)
        pred_rot = rodrigues(pred_pose)
        pred_smpl = lbs(model, pred_rot, pred_betas)
        pred_vertices = pred_smpl + 0.01 * level * rng.standard_normal(pred_smpl.shape)
        out.append(dict(pose=pose, betas=betas, cam=cam, center=center, scale=scale, pred_pose=pred_pose,
                        pred_betas=pred_betas, pred_cam=pred_cam, gt_vertices=gt_vertices,
                        pred_rotmat=pred_rot.astype(np.float32), pred_vertices_smpl=pred_smpl.astype(np.float32),
                        pred_vertices=pred_vertices.astype(np.float32)))
    return out


def gt_s24(model, sample, rng, noise_m=0.005):
    s = gt24_from_mesh(model["j_h36m"], sample["gt_vertices"])
    s[H36M_TO_GT24, :3] += noise_m * rng.standard_normal((17, 3))
    return s


def part2d(model, sample, rng):
    """2D joints (x, y, conf) in original pixels: the GT joints projected by the GT camera, then uncropped."""
    j17 = model["j_h36m"] @ sample["gt_vertices"]
    part = np.zeros((24, 3))
    s, tx, ty = sample["cam"]
    h = 200.0 * sample["scale"]
    for j, slot in enumerate(H36M_TO_GT24):
        u = 0.5 * CROP * (1 + s * (j17[j, 0] + tx))
        v = 0.5 * CROP * (1 + s * (j17[j, 1] + ty))
        part[slot] = [(h / CROP) * (u - 0.5 * CROP) + sample["center"][0],
                      (h / CROP) * (v - 0.5 * CROP) + sample["center"][1], 1.0]
    if rng.random() < 0.3:  # an occluded joint: all-zero row, confidence 0
        part[rng.integers(0, 12)] = 0.0
    return part


def person_image(mask, rng):
    """A small RGB image: a smooth background with two boxes and a flat-coloured person."""
    yy, xx = np.mgrid[0:IMG_H, 0:IMG_W]
    base = rng.uniform(40, 200, size=3)
    img = np.stack([base[c] + 0.6 * xx - 0.4 * yy for c in range(3)], axis=-1)
    for _ in range(2):
        x0, y0 = rng.integers(0, IMG_W - 10), rng.integers(0, IMG_H - 10)
        img[y0:y0 + rng.integers(4, 10), x0:x0 + rng.integers(4, 10)] = rng.uniform(0, 255, size=3)
    img[mask > 0] = rng.uniform(0, 255, size=3)
    return np.clip(img, 0, 255).astype(np.uint8)


def fixed_strings(names, kind):
    width = max(len(n) for n in names)
    return np.array(names, dtype=("|S%d" if kind == "bytes" else "<U%d") % width)


# ------------------------------------------------------------------------------------------------------------
def main():
    for sub in ["body", "h36m", "lsp", "lsp_predictions", "partial_root"]:
        shutil.rmtree(os.path.join(HERE, sub), ignore_errors=True)
    for f in os.listdir(HERE):
        if f.endswith((".npz", ".csv", ".json")):
            os.remove(os.path.join(HERE, f))
    os.makedirs(os.path.join(HERE, "body"))

    neutral = make_body_models()
    male = gendered(neutral, 1.06, 1)
    female = gendered(neutral, 0.94, 2)
    V = neutral["v_template"].shape[0]
    save_smpl_npz(os.path.join(HERE, "body/smpl_neutral.npz"), neutral, np.uint32, 4294967295, True, True)
    save_smpl_npz(os.path.join(HERE, "body/smpl_male.npz"), male, np.int64, 4294967295, False, False)
    save_smpl_npz(os.path.join(HERE, "body/smpl_female.npz"), female, np.int64, -1, False, True)
    np.save(os.path.join(HERE, "body/J_regressor_h36m.npy"), np.asfortranarray(neutral["j_h36m"]))
    assert np.load(os.path.join(HERE, "body/J_regressor_h36m.npy")).flags.f_contiguous
    wide = np.concatenate([neutral["j_h36m"], np.zeros((17, 3))], axis=1)
    np.save(os.path.join(HERE, "body/J_regressor_h36m_wide.npy"), wide)
    # Everything below uses the models as the C++ code will see them (float32 arrays).
    def as_f32(m):
        return {k: (v.astype(np.float32).astype(np.float64) if k != "faces" else v) for k, v in m.items()}
    neutral, male, female = as_f32(neutral), as_f32(male), as_f32(female)

    rows = []   # expected per-sample losses
    summary = []

    def add_rows(dataset, mesh, values):
        for i, (iou, mpjpe, rec, shape) in enumerate(values):
            rows.append((dataset, mesh, i, iou, mpjpe, rec, shape))

    # ---- Human3.6M protocol 2 (S9, S11): `S`, bytes |S17 imgname, GraphCMR outputs in one file. ----
    rng = np.random.default_rng(1)
    smp = make_samples(neutral, N, 101)
    names = ["images/s%d_%02d.png" % (9 if i < N // 2 else 11, i) for i in range(N)]
    S = np.stack([gt_s24(neutral, s, rng) for s in smp])
    S[3, [0, 5]] = 0.0                  # two evaluation joints missing (R ankle, L ankle)
    S[5] = 0.0                          # no joint has ground truth: MPJPE and REC are NaN
    keep = [14, 2, 3]                   # only 2 evaluation joints (+ the pelvis slot): MPJPE yes, REC NaN
    drop = [k for k in range(24) if k not in keep]
    S[7, drop] = 0.0
    np.savez(os.path.join(HERE, "h36m_p2.npz"), imgname=fixed_strings(names, "bytes"),
             center=np.stack([s["center"] for s in smp]), scale=np.array([s["scale"] for s in smp]), S=S)
    np.savez(os.path.join(HERE, "h36m_p2_predictions.npz"),
             pred_vertices=np.stack([s["pred_vertices"] for s in smp]),
             pred_vertices_smpl=np.stack([s["pred_vertices_smpl"] for s in smp]),
             pred_camera=np.stack([s["pred_cam"] for s in smp]).astype(np.float32),
             pred_rotmat=np.stack([s["pred_rotmat"] for s in smp]),
             pred_betas=np.stack([s["pred_betas"] for s in smp]).astype(np.float32))
    np.savez(os.path.join(HERE, "h36m_p2_predictions_23.npz"),
             pred_vertices=np.stack([s["pred_vertices"] for s in smp[:N - 1]]),
             pred_camera=np.stack([s["pred_cam"] for s in smp[:N - 1]]).astype(np.float32))
    for i, s in enumerate(smp):
        sil = uncrop(render_silhouette(s["gt_vertices"], neutral["faces"], s["cam"]), s["center"], s["scale"],
                     (IMG_H, IMG_W))
        write_png(os.path.join(HERE, "h36m", names[i]), person_image(sil, rng))
        if i in (0, 1, 2):  # an image root that holds only 3 of the 24 images
            write_png(os.path.join(HERE, "partial_root", names[i]), person_image(sil, rng))
    for mesh in ["pred_vertices", "pred_vertices_smpl"]:
        add_rows("h36m_p2", mesh, [(np.nan,) + joint_losses(s[mesh], neutral["j_h36m"], S[i]) + (np.nan,)
                                   for i, s in enumerate(smp)])

    # ---- LSP test: `part`, `maskname`, `partname`, unicode <U17 imgname, int64 center; per-batch outputs. ----
    rng = np.random.default_rng(2)
    smp = make_samples(neutral, N, 202)
    smp[4]["pred_cam"][0] = 0.3        # scale below 0.446: beyond the far plane, empty silhouette
    smp[9]["pred_cam"][0] = -0.8       # a mirrored camera: renders nothing
    smp[13]["pred_cam"][:] = np.nan    # a NaN camera: renders nothing
    for s in smp:                      # integer centres, as some files store them
        s["center"] = np.round(s["center"])
    names = ["images/im%04d.png" % (1001 + i) for i in range(N)]
    masknames = ["masks/im%04d_segmentation.png" % (1001 + i) for i in range(N)]
    partnames = ["parts/im%04d_part.png" % (1001 + i) for i in range(N)]
    values = []
    conf = np.zeros((4,), dtype=np.int64)  # tp, fp, fn, tn (person = positive)
    for i, s in enumerate(smp):
        gt = uncrop(render_silhouette(s["gt_vertices"], neutral["faces"], s["cam"]), s["center"], s["scale"],
                    (IMG_H, IMG_W))
        write_png(os.path.join(HERE, "lsp", names[i]), person_image(gt, rng))
        write_png(os.path.join(HERE, "lsp/upi-s1h", masknames[i]), gt)
        part = np.where(gt > 0, 1 + (np.arange(IMG_W)[None, :] > s["center"][0]), 0).astype(np.uint8)
        write_png(os.path.join(HERE, "lsp/upi-s1h", partnames[i]), part)
        pred = uncrop(render_silhouette(s["pred_vertices"], neutral["faces"], s["pred_cam"].astype(np.float32)),
                      s["center"], s["scale"], (IMG_H, IMG_W))
        values.append((mask_iou(pred, gt), np.nan, np.nan, np.nan))
        p, g = pred > 0, gt > 0
        conf += [np.sum(p & g), np.sum(p & ~g), np.sum(~p & g), np.sum(~p & ~g)]
    add_rows("lsp", "pred_vertices", values)
    tp, fp, fn, tn = [int(c) for c in conf]
    f1_person, f1_bg = 2 * tp / (2 * tp + fp + fn), 2 * tn / (2 * tn + fn + fp)
    summary.append(("lsp", tp, fp, fn, tn, (tp + tn) / (tp + fp + fn + tn), f1_person, f1_bg,
                    0.5 * (f1_person + f1_bg)))
    np.savez(os.path.join(HERE, "lsp_test.npz"), imgname=fixed_strings(names, "unicode"),
             center=np.stack([s["center"] for s in smp]).astype(np.int64),
             scale=np.array([s["scale"] for s in smp]),
             part=np.stack([part2d(neutral, s, rng) for s in smp]),
             maskname=fixed_strings(masknames, "unicode"), partname=fixed_strings(partnames, "unicode"))
    # GraphCMR outputs written per batch of 2 (batch_0 .. batch_11: numeric, not lexical, order).
    os.makedirs(os.path.join(HERE, "lsp_predictions"))
    for b in range(N // 2):
        part_s = smp[2 * b:2 * b + 2]
        np.savez(os.path.join(HERE, "lsp_predictions", "batch_%d.npz" % b),
                 pred_vertices=np.stack([s["pred_vertices"] for s in part_s]),
                 pred_camera=np.stack([s["pred_cam"] for s in part_s]).astype(np.float32),
                 pred_betas=np.stack([s["pred_betas"] for s in part_s]).astype(np.float32))

    # ---- UP-3D test: `pose`, `shape`, `part`; SPIN's --result_file (pose, betas, camera, pred_joints). ----
    rng = np.random.default_rng(3)
    smp = make_samples(neutral, N, 303)
    names = ["up-3d/%05d_image.png" % (i * 7) for i in range(N)]
    np.savez(os.path.join(HERE, "up3d_test.npz"), imgname=fixed_strings(names, "unicode"),
             center=np.stack([s["center"] for s in smp]), scale=np.array([s["scale"] for s in smp]),
             pose=np.stack([s["pose"] for s in smp]), shape=np.stack([s["betas"] for s in smp]),
             part=np.stack([part2d(neutral, s, rng) for s in smp]))
    values, pred_joints = [], []
    for s in smp:
        pv = lbs(neutral, rodrigues(s["pred_pose"]), s["pred_betas"])  # SPIN: the mesh of the parameters
        j17 = neutral["j_h36m"] @ pv
        pred_joints.append(j17 - j17[0])
        values.append((np.nan,) + joint_losses(pv, neutral["j_h36m"], gt24_from_mesh(neutral["j_h36m"], s["gt_vertices"]))
                      + (shape_error_mm(pv, s["gt_vertices"]),))
    add_rows("up3d", "parameters", values)
    np.savez(os.path.join(HERE, "up3d_spin_results.npz"), pred_joints=np.stack(pred_joints),
             pose=np.stack([s["pred_pose"] for s in smp]), betas=np.stack([s["pred_betas"] for s in smp]),
             camera=np.stack([s["pred_cam"] for s in smp]))

    # ---- 3DPW test: `pose`, `shape`, `gender`; GT meshes from the gendered models. ----
    rng = np.random.default_rng(4)
    smp = make_samples(neutral, N, 404)
    genders = ["m" if rng.random() < 0.5 else "f" for _ in range(N)]
    names = ["imageFiles/downtown_walking_00/image_%05d.jpg" % i for i in range(N)]
    values = []
    for s, g in zip(smp, genders):
        gt_v = lbs(male if g == "m" else female, rodrigues(s["pose"]), s["betas"])
        values.append((np.nan,) + joint_losses(s["pred_vertices"], neutral["j_h36m"],
                                               gt24_from_mesh(neutral["j_h36m"], gt_v))
                      + (shape_error_mm(s["pred_vertices"], gt_v),))
    add_rows("3dpw", "pred_vertices", values)
    np.savez(os.path.join(HERE, "3dpw_test.npz"), imgname=fixed_strings(names, "unicode"),
             center=np.stack([s["center"] for s in smp]), scale=np.array([s["scale"] for s in smp]),
             pose=np.stack([s["pose"] for s in smp]), shape=np.stack([s["betas"] for s in smp]),
             gender=fixed_strings(genders, "unicode"))
    np.savez(os.path.join(HERE, "3dpw_predictions.npz"),
             pred_vertices=np.stack([s["pred_vertices"] for s in smp]),
             pred_camera=np.stack([s["pred_cam"] for s in smp]).astype(np.float32))

    # ---- MPI-INF-3DHP test: `part`, `S`, bytes imgname of varying length. ----
    rng = np.random.default_rng(5)
    smp = make_samples(neutral, N, 505)
    names = ["mpi_inf_3dhp_test_set/TS%d/imageSequence/img_%06d.jpg" % (1 + i % 6, 1 + 37 * i) for i in range(N)]
    S = np.stack([gt_s24(neutral, s, rng, noise_m=0.01) for s in smp])
    S[2, [1, 10]] = 0.0
    np.savez(os.path.join(HERE, "mpi_inf_3dhp_test.npz"), imgname=fixed_strings(names, "bytes"),
             center=np.stack([s["center"] for s in smp]), scale=np.array([s["scale"] for s in smp]),
             part=np.stack([part2d(neutral, s, rng) for s in smp]), S=S)
    np.savez(os.path.join(HERE, "mpi_inf_3dhp_predictions.npz"),
             pred_vertices=np.stack([s["pred_vertices"] for s in smp]),
             pred_camera=np.stack([s["pred_cam"] for s in smp]).astype(np.float32))
    add_rows("mpi_inf_3dhp", "pred_vertices",
             [(np.nan,) + joint_losses(s["pred_vertices"], neutral["j_h36m"], S[i]) + (np.nan,)
              for i, s in enumerate(smp)])

    # ---- Dataset descriptions (paths relative to this folder). ----
    def write_json(name, text):
        with open(os.path.join(HERE, name), "w") as f:
            f.write(text)
    model_keys = ('  "body_model": "body/smpl_neutral.npz",\n'
                  '  "regressor": "body/J_regressor_h36m.npy"')
    write_json("h36m_p2.json", '{\n  "name": "h36m-p2",\n  "dataset": "h36m_p2.npz",\n'
               '  "predictions": "h36m_p2_predictions.npz",\n  "image_root": "h36m",\n' + model_keys + "\n}\n")
    write_json("lsp.json", '{\n  "name": "lsp",\n  "dataset": "lsp_test.npz",\n'
               '  "predictions": "lsp_predictions",\n  "image_root": "lsp",\n  "mask_root": "lsp/upi-s1h",\n'
               '  "body_model": "body/smpl_neutral.npz"\n}\n')
    write_json("up3d.json", '{\n  "name": "up3d",\n  "dataset": "up3d_test.npz",\n'
               '  "predictions": "up3d_spin_results.npz",\n' + model_keys + "\n}\n")
    write_json("3dpw.json", '{\n  "name": "3dpw",\n  "dataset": "3dpw_test.npz",\n'
               '  "predictions": "3dpw_predictions.npz",\n' + model_keys + ',\n'
               '  "body_model_male": "body/smpl_male.npz",\n  "body_model_female": "body/smpl_female.npz",\n'
               '  "in_distribution": false\n}\n')
    write_json("mpi_inf_3dhp.json", '{\n  "name": "mpi-inf-3dhp",\n  "dataset": "mpi_inf_3dhp_test.npz",\n'
               '  "predictions": "mpi_inf_3dhp_predictions.npz",\n' + model_keys + "\n}\n")

    def fmt(v):
        return "" if isinstance(v, float) and np.isnan(v) else repr(float(v)) if isinstance(v, float) else str(v)
    with open(os.path.join(HERE, "expected_losses.csv"), "w") as f:
        f.write("dataset,mesh,index,mask_iou,mpjpe_mm,rec_mm,shape_mm\n")
        for r in rows:
            f.write(",".join([r[0], r[1], str(r[2])] + [fmt(float(v)) for v in r[3:]]) + "\n")
    with open(os.path.join(HERE, "expected_mask_summary.csv"), "w") as f:
        f.write("dataset,tp,fp,fn,tn,accuracy,person_f1,background_f1,mean_f1\n")
        for r in summary:
            f.write(",".join([r[0]] + [str(v) for v in r[1:5]] + [repr(float(v)) for v in r[5:]]) + "\n")
    print("V = %d vertices, F = %d faces" % (V, neutral["faces"].shape[0]))


if __name__ == "__main__":
    main()
