#!/usr/bin/python3
"""Writes the seed corpora of the libFuzzer harnesses into fuzz/corpus/<harness>/ (committed).

Run from the repository root with the system interpreter (standard library only):

    python3 fuzz/make_seeds.py

Seeds: the numpy-written .npy/.npz fixtures of tests/fixtures/io (good and malformed), small arrays of several dtypes
in both byte orders and both memory orders, stored and deflated archives, a tiny SMPL-layout body model, the
predictions and CSV files of the harnesses' tiny dataset (fuzz/tiny_dataset.h: 6 samples, a 50-vertex model),
dataset descriptions, and the structures the readers once got wrong: a zero extent beside extents whose
product overflows int64, in C and Fortran order; a first CSV cell that starts with a UTF-8 byte-order mark.
Deterministic: the same script writes the same bytes (zip timestamps fixed at 1980-01-01).
"""
import os
import shutil
import struct
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "fuzz", "corpus")
FIXTURES = os.path.join(ROOT, "tests", "fixtures", "io")
SMPL_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
OVERFLOW_SHAPE = "(1099511627776, 1099511627776, 0)"
SEP = b"\n--8<--\n"  # fuzz/fuzz_util.h SplitParts


def seed(harness, name, data):
    d = os.path.join(OUT, harness)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode("utf-8"))


def header_dict(descr, shape, fortran=False):
    if isinstance(shape, tuple):
        shape = "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    return "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (descr, "True" if fortran else "False", shape)


def npy(descr, shape, payload=b"", fortran=False):
    """A .npy file (version 1.0) with numpy's 64-byte header alignment."""
    h = header_dict(descr, shape, fortran)
    pad = (64 - (10 + len(h) + 1) % 64) % 64
    h = h + " " * pad + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode("latin-1") + payload


def npz(members, compressed=False):
    """An .npz archive: members {key: npy bytes} in order, like numpy.savez(_compressed)."""
    import io
    buf = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", method) as z:
        for key, data in members:
            info = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            z.writestr(info, data)
    return buf.getvalue()


def f32(shape, values):
    return npy("<f4", tuple(shape), struct.pack("<%df" % len(values), *values))


def f64(shape, values):
    return npy("<f8", tuple(shape), struct.pack("<%dd" % len(values), *values))


def i64(shape, values):
    return npy("<i8", tuple(shape), struct.pack("<%dq" % len(values), *values))


def u32(shape, values):
    return npy("<u4", tuple(shape), struct.pack("<%dI" % len(values), *values))


def tiny_body_model():
    """A valid SMPL-layout model: one vertex per joint (weights and J_regressor the identity), 2 betas, 8 faces."""
    v = 24
    template = []
    for k in range(v):
        template += [0.05 * (k % 5), 0.1 * (k // 5), 0.01 * k]
    shapedirs = [0.001 * ((i * 7) % 11) for i in range(v * 3 * 2)]
    eye = [1.0 if r == c else 0.0 for r in range(24) for c in range(v)]
    weights = [1.0 if r == c else 0.0 for r in range(v) for c in range(24)]
    kintree = [4294967295] + SMPL_PARENTS[1:] + list(range(24))
    faces = []
    for t in range(8):
        faces += [t, t + 1, t + 2]
    return npz([("v_template", f64((v, 3), template)), ("shapedirs", f64((v, 3, 2), shapedirs)),
                ("J_regressor", f64((24, v), eye)), ("weights", f64((v, 24), weights)),
                ("kintree_table", u32((2, 24), kintree)), ("f", u32((8, 3), faces))])


def tiny_predictions(first, count, compressed=False):
    verts, cams, betas = [], [], []
    for i in range(first, first + count):
        verts += [0.01 * ((r + i) % 9) for r in range(50 * 3)]
        cams += [0.9 + 0.01 * i, 0.01, -0.02]
        betas += [0.1 * i, -0.2]
    return npz([("pred_vertices", f32((count, 50, 3), verts)), ("pred_camera", f32((count, 3), cams)),
                ("pred_betas", f32((count, 2), betas))], compressed)


def main():
    # Every corpus but learn_models' (fuzz/make_learn_corpus.py writes that one).
    for h in os.listdir(OUT) if os.path.isdir(OUT) else []:
        if h != "learn_models":
            shutil.rmtree(os.path.join(OUT, h), ignore_errors=True)
    # numpy-written fixtures, good and malformed (tests/fixtures/io/make_fixtures.py).
    for name in sorted(os.listdir(FIXTURES)):
        with open(os.path.join(FIXTURES, name), "rb") as f:
            data = f.read()
        if name.endswith(".npy"):
            seed("npy", name, data)
            if data[:6] == b"\x93NUMPY" and len(data) >= 10 and data[6] in (1, 2, 3):
                n = struct.unpack("<H", data[8:10])[0] if data[6] == 1 else struct.unpack("<I", data[8:12])[0]
                start = 10 if data[6] == 1 else 12
                seed("npy_header", name + ".txt", data[start:start + n])
        elif name.endswith(".npz"):
            seed("npz", name, data)
    # A zero extent beside extents whose product overflows; empty Fortran arrays.
    for fortran, tag in ((False, "c"), (True, "f")):
        seed("npy_header", "overflow_zero_%s.txt" % tag, header_dict("<f4", OVERFLOW_SHAPE, fortran))
        seed("npy", "overflow_zero_%s.npy" % tag, npy("<f4", OVERFLOW_SHAPE, b"", fortran))
        seed("npz", "overflow_zero_%s.npz" % tag, npz([("S", npy("<f4", OVERFLOW_SHAPE, b"", fortran))]))
        seed("npy", "empty_3x0x5_%s.npy" % tag, npy(">i8", (3, 0, 5), b"", fortran))
        seed("npy", "big_endian_2x3_%s.npy" % tag, npy(">f8", (2, 3), struct.pack(">6d", *range(6)), fortran))
    seed("npy", "unicode_2.npy", npy("<U3", (2,), "abcdé\0".encode("utf-32-le")))
    # bench_io: a shape tuple past the parser's item cap (1024) and a descr longer than its message excerpt.
    seed("npy_header", "tuple_1100_extents.txt", header_dict("<f4", tuple([1] * 1100)))
    seed("npy_header", "descr_2000_chars.txt", header_dict("<" + "f" * 2000, (1,)))
    # The tiny dataset's files.
    seed("body_model", "tiny.npz", tiny_body_model())
    seed("npz", "tiny_predictions_stored.npz", tiny_predictions(0, 2))
    seed("npz", "tiny_predictions_compressed.npz", tiny_predictions(0, 2, compressed=True))
    seed("predictions", "one_batch.bin", tiny_predictions(0, 6))
    seed("predictions", "two_batches.bin", tiny_predictions(0, 3) + SEP + tiny_predictions(3, 3, compressed=True))
    scores = "index,feature_badness,feature_valid,feature_ms,time_badness,time_valid\n" + "".join(
        "%d,%g,1,0.5,%s,%d\n" % (i, 0.1 * i, "" if i == 0 else "%g" % (0.3 * i), 0 if i == 0 else 1) for i in range(6))
    losses = "index,mask_iou,mpjpe_mm,rec_mm,shape_mm\n" + "".join(
        "%d,%g,%g,%g,\n" % (i, 0.9 - 0.1 * i, 30 + 7 * i, 20 + 3 * i) for i in range(6))
    seed("score_csv", "scores.csv", b"\0" + scores.encode())
    seed("score_csv", "losses.csv", b"\1" + losses.encode())
    seed("csv", "scores.csv", b"\0" + scores.encode())
    # Image headers (io/image_header.h): a PNG signature + IHDR, baseline and progressive JPEG with an APP0
    # before the SOF, and a truncated PNG.
    be16 = lambda v: struct.pack(">H", v)
    png = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">II", 640, 480) + b"\x08\x02\0\0\0"
    seed("image_header", "ihdr.png", png)
    seed("image_header", "truncated.png", png[:20])
    for sof, name in ((0xC0, "baseline.jpg"), (0xC2, "progressive.jpg")):
        app0 = b"\xFF\xE0" + be16(16) + b"JFIF\0" + bytes(9)
        frame = b"\xFF" + bytes([sof]) + be16(17) + b"\x08" + be16(576) + be16(768) + bytes(12)
        seed("image_header", name, b"\xFF\xD8" + app0 + frame + b"\xFF\xDA" + be16(8) + bytes(6) + b"\xFF\xD9")
    seed("csv", "quoted.csv", b"\0" + "\ufeffname,\"a \"\"b\"\"\",c\r\n\"x,y\",\"line\nbreak\",\n".encode())
    seed("csv", "cells_bom_first.bin", b"\1" + "\ufeffindex\x1fscore\x1e1\x1f0.5\x1e\x1f".encode())
    seed("csv", "cells_one_column_empty.bin", b"\1a\x1e\x1e")
    seed("dataset_json", "full.json",
         '{"name": "tiny", "dataset": "dataset.npz", "predictions": "predictions.npz", "body_model": "body.npz", '
         '"mesh": "pred_vertices", "in_distribution": false}')
    seed("dataset_json", "minimal.json", '{"dataset": "dataset.npz", "body_model": "body.npz"}')
    seed("dataset_json", "bad_type.json", '{"dataset": 3, "synthetic": "yes"}')
    # Reject rules (monitors/reject_rules.h): what calibrate writes, hand-edited variants, and the hostile shapes
    # of the reliability probe (nesting past the reader's depth cap, a long value, an empty list).
    rules = ('{"schema": "posewatch.reject_rules/1", "rules": ['
             '{"monitor": "canny", "max_badness": 0.8, "reject_if_invalid": true, "bin": {"feature": "all"}, '
             '"guarantee": "failure recall >= 0.9"}, '
             '{"monitor": "feature", "max_badness": "inf", "bin": {"feature": "box_height_px", "min_px": 80, '
             '"max_px": "inf"}}, '
             '{"monitor": "time", "max_badness": -1, "bin": {"feature": "domain", "domain": "street"}}], '
             '"calibration": {"n": 200, "epsilon": 0.1}}')
    seed("reject_rules", "calibrated.json", rules)
    seed("reject_rules", "empty_list.json", '{"schema": "posewatch.reject_rules/1", "rules": []}')
    seed("reject_rules", "wrong_types.json",
         '{"schema": "posewatch.reject_rules/1", "rules": [{"monitor": 3, "max_badness": "high", "bin": 7}]}')
    seed("reject_rules", "nested_100.json", '{"schema": "posewatch.reject_rules/1", "rules": ' + "[" * 100 + "]" * 100 + "}")
    seed("reject_rules", "long_value.json",
         '{"schema": "posewatch.reject_rules/1", "rules": [{"monitor": "canny", "max_badness": "' + "h" * 5000 + '"}]}')
    # Score shard metadata lines (pipeline/score_shard.h).
    line = ('#{"count":2,"dataset":"studio","fingerprint":"fnv1a64:0123456789abcdef","rows":2,'
            '"rule":"contiguous_by_frames/1","samples":4,"schema":"posewatch.score_shard/1","sequences":[0,3],'
            '"settings":{"monitors":"canny","time_history":5},"shard":0}')
    seed("shard_line", "shard0of2.txt", line)
    seed("shard_line", "one_shard.txt", line.replace('"count":2', '"count":1').replace('"samples":4', '"samples":2'))
    seed("shard_line", "huge_samples.txt", line.replace('"samples":4', '"samples":1000000000000000'))
    seed("shard_line", "nested_100.txt", line.replace('"settings":{', '"settings":{"x":' + "[" * 100 + "]" * 100 + ','))
    seed("shard_line", "wrong_types.txt", '#{"schema":"posewatch.score_shard/1","shard":"0","count":1e300}')
    # MOT-challenge box files (video/person_detector.h): det.txt / gt.txt rows, comments, CRLF, and the rows the
    # reader refuses (a NUL inside a field, a frame or a coordinate beyond any video).
    seed("mot_boxes", "det.txt", "1,-1,794.2,47.5,71.2,174.8,67.5,-1,-1,-1\n1,-1,164.1,19.6,66.5,163.2,29.4,-1,-1,-1\n"
                                 "2,-1,875.4,39.9,25.3,145.0,19.6,-1,-1,-1\n")
    seed("mot_boxes", "gt_crlf_comments.txt", "# frame,id,left,top,width,height,conf\r\n1,1,912,484,97,109,0,7,1\r\n"
                                              "\r\n3,2,-20,-10,60,120,1,1,0.9\r\n")
    seed("mot_boxes", "nul_in_field.txt", b"1,1,12\x00\x00777,8,30,48,1\n")
    seed("mot_boxes", "huge_values.txt", "1e300,1,1,8,30,48,1\n1,1,1e300,8,30,48,1\n1,1,5,5,1e7,48,1\n")
    for h in sorted(os.listdir(OUT)):
        print("%-13s %3d seeds" % (h, len(os.listdir(os.path.join(OUT, h)))))


if __name__ == "__main__":
    main()
