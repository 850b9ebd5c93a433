#!/usr/bin/python3
"""Generates the io module's test fixtures with Debian's numpy, and verifies the C++ writer's output.

Run from the repository root with the system interpreter (it needs only numpy):

    /usr/bin/python3 tests/data/io/make_fixtures.py                 # (1) numpy-written fixtures + malformed files
    /usr/bin/python3 tests/data/io/make_fixtures.py --cpp-tool build-io/tests/io_make_reference
                                                                     # (2) + C++-written reference archives

The test suite never runs Python; everything it needs is committed next to this script.

Known answers by construction
-----------------------------
Numeric fixtures have shape (2, 3, 4) (24 elements) and element i (its C-order linear index) equals
value(dtype, i) below. tests/io/fixture_values.h implements the same formulas, so the C++ tests compare every
element - in little-endian, big-endian and Fortran-ordered files - against an independently built answer.
Every float formula is a dyadic rational, exact in float16/32/64, so comparisons are exact.

The C++ writer -> numpy check (no Python at test time)
------------------------------------------------------
`--cpp-tool` runs the small C++ program tests/io/make_reference.cc, which writes cpp_reference_stored.npz and
cpp_reference_compressed.npz with posewatch's NpzWriter from the arrays in tests/io/reference_arrays.h. This
script then loads both with numpy and checks every member's dtype, shape and values against the same formulas,
that each member's bytes equal what numpy itself writes for that array, the zip metadata (names, order, method,
the 1980-01-01 timestamp) and the CRCs. Only when all of that passes are the files left in place; the test
NpzWriter.BytesMatchTheNumpyVerifiedReference then requires the C++ writer to reproduce them byte for byte.
The compressed reference depends on zlib's deflate output (Debian 12: zlib 1.2.13); if zlib changes, rerun (2).

Malformed inputs and the status code each must give (asserted in tests/io/npy_test.cc and npz_test.cc)
-----------------------------------------------------------------------------------------------------
    bad_empty.npy              0 bytes                                        DATA_LOSS
    bad_magic.npy              "\\x93NUMPZ"                                   DATA_LOSS
    bad_truncated_header.npy   cut inside the header                          DATA_LOSS
    bad_truncated_data.npy     cut 5 bytes before the end of the data         DATA_LOSS
    bad_shape_lies.npy         header (2, 3) float32, 8 floats of data        DATA_LOSS
    bad_version.npy            format version 4.0                             UNIMPLEMENTED
    bad_object.npy             object array (a pickle)                        UNIMPLEMENTED
    bad_structured.npy         structured dtype [('x','<f4'),('y','<i4')]     UNIMPLEMENTED
    bad_complex.npy            complex64                                      UNIMPLEMENTED
    bad_datetime.npy           datetime64[s]                                  UNIMPLEMENTED
    bad_dict_syntax.npy        missing comma between dict entries             DATA_LOSS
    bad_not_a_dict.npy         header is a list                               DATA_LOSS
    bad_missing_key.npy        no 'fortran_order'                             DATA_LOSS
    bad_extra_key.npy          an extra 'order' key                           DATA_LOSS
    bad_fortran_type.npy       'fortran_order': 0                             DATA_LOSS
    bad_negative_dim.npy       shape (-1, 3)                                  DATA_LOSS
    bad_zero_width.npy         descr '|S0'                                    DATA_LOSS
    bad_v3_utf8.npy            version 3.0 header with invalid UTF-8          DATA_LOSS
    bad_shape_overflow.npy     shape (2**32, 2**32, 4): product overflows     OUT_OF_RANGE
    bad_absurd_size.npy        shape (2**40,) float64 = 8 TiB, 0 data bytes   OUT_OF_RANGE
    bad_header_len.npy         version 2.0 header length 0x7FFFFFF0           OUT_OF_RANGE
    bad_too_many_dims.npy      33 dimensions                                  OUT_OF_RANGE
    bad_empty.npz              0 bytes                                        DATA_LOSS (Open)
    bad_not_zip.npz            an .npy file, not a zip                        DATA_LOSS (Open)
    bad_truncated.npz          the first 60% of savez_stored.npz              DATA_LOSS (Open)
    bad_members.npz            good.npy                                       OK
                               notes.txt (text, not an .npy)                  DATA_LOSS (Read)
                               corrupt.npy (one payload byte flipped)         DATA_LOSS (Read: CRC)
                               lies.npy (header shape larger than the data)   DATA_LOSS (Read)
"""

import argparse
import io
import os
import struct
import subprocess
import sys
import tempfile
import zipfile

import numpy as np
from numpy.lib import format as npformat

HERE = os.path.dirname(os.path.abspath(__file__))
SEED = 20200920  # the paper's conference month; any fixed value works
SHAPE = (2, 3, 4)
N = 24

NUMERIC = ["bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
           "float16", "float32", "float64"]
SINGLE_BYTE = {"bool", "int8", "uint8"}

# Six strings: empty, ASCII, Latin-1, BMP (euro sign), astral plane (U+1D11E), combining-free accents.
UNICODE_WORDS = ["", "a", "\u00e4\u00f6", "\u20acuro", "\U0001D11E clef", "na\u00efve"]


def value(dtype, i):
    """Element i (C-order linear index) of every numeric fixture. Mirrored in tests/io/fixture_values.h."""
    if dtype == "bool":
        return i % 3 == 0
    if dtype == "int8":
        return 5 * i - 60
    if dtype == "uint8":
        return 10 * i + 3
    if dtype == "int16":
        return 1000 * i - 12000
    if dtype == "uint16":
        return 2000 * i + 7
    if dtype == "int32":
        return 100000007 * i - 1200000000
    if dtype == "uint32":
        return 150000001 * i + 5
    if dtype == "int64":
        return 400000000000000007 * i - 4600000000000000000
    if dtype == "uint64":
        return 800000000000000001 * i + 1
    if dtype == "float16":
        return (i - 10) * 0.25
    if dtype == "float32":
        return (i - 10) * 0.125 + i * i / 1024.0
    if dtype == "float64":
        return (i - 10) * 0.125 + i * i / 1024.0 + i * 2.0 ** -40
    raise ValueError(dtype)


def bytes_word(i):
    """Element i of the fixed-width bytes fixtures: b'x0', b'x1y', b'x2yy', ..."""
    return b"x" + str(i).encode() + b"y" * i


def numeric(dtype, shape=SHAPE):
    count = int(np.prod(shape))
    return np.array([value(dtype, i) for i in range(count)], dtype=dtype).reshape(shape)


def write(name, data):
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)


def save(name, array, version=None):
    buf = io.BytesIO()
    npformat.write_array(buf, array, version=version, allow_pickle=True)
    write(name, buf.getvalue())
    return buf.getvalue()


def raw_npy(header_text, data=b"", version=(1, 0), length=None):
    """An .npy with a hand-written header (for malformed files); padded like numpy's."""
    header = header_text.encode("latin1") if isinstance(header_text, str) else header_text
    fmt = "<H" if version == (1, 0) else "<I"
    prefix_len = 6 + 2 + struct.calcsize(fmt)
    pad = 64 - ((prefix_len + len(header) + 1) % 64)
    header = header + b" " * pad + b"\n"
    n = len(header) if length is None else length
    return b"\x93NUMPY" + bytes(version) + struct.pack(fmt, n) + header + data


def make_valid():
    for dtype in NUMERIC:
        a = numeric(dtype)
        save("num_%s_le.npy" % dtype, a.astype(a.dtype.newbyteorder("<")))
        f = np.asfortranarray(a)
        assert f.flags.f_contiguous and not f.flags.c_contiguous
        save("num_%s_f.npy" % dtype, f)
        if dtype not in SINGLE_BYTE:
            be = a.astype(a.dtype.newbyteorder(">"))
            assert be.dtype.str.startswith(">")
            save("num_%s_be.npy" % dtype, be)
    # Big-endian and Fortran at once, and a 2-d Fortran array.
    save("num_float64_be_f.npy", np.asfortranarray(numeric("float64").astype(">f8")))
    save("num_int32_f2d.npy", np.asfortranarray(numeric("int32", (4, 6))))

    words = np.array([bytes_word(i) for i in range(6)], dtype="S7").reshape(2, 3)
    save("bytes_2x3.npy", words)
    uni = np.array(UNICODE_WORDS, dtype="<U6").reshape(2, 3)
    save("unicode_le.npy", uni)
    save("unicode_be.npy", uni.astype(">U6"))
    save("unicode_f.npy", np.asfortranarray(uni))

    save("v2_float32.npy", numeric("float32"), version=(2, 0))
    save("v3_float32.npy", numeric("float32"), version=(3, 0))
    save("zero_d.npy", np.array(3.5, dtype=np.float64))
    save("empty_0x3.npy", np.zeros((0, 3), dtype=np.float32))

    members = dict(positions=numeric("float32"), counts=numeric("int64"), names=uni,
                   scalar=np.array(3.5), empty=np.zeros((0, 3), np.float32), flags=numeric("bool"))
    np.savez(os.path.join(HERE, "savez_stored.npz"), **members)
    rng = np.random.default_rng(SEED)
    noise = rng.standard_normal(64)
    np.savez_compressed(os.path.join(HERE, "savez_compressed.npz"), noise=noise, **members)
    with open(os.path.join(HERE, "noise_expected.txt"), "w") as f:
        f.write("".join("%r\n" % float(v) for v in noise))


def make_malformed():
    good = save("tmp_good.npy", numeric("float32"))
    os.remove(os.path.join(HERE, "tmp_good.npy"))
    write("bad_empty.npy", b"")
    write("bad_magic.npy", b"\x93NUMPZ" + good[6:])
    write("bad_truncated_header.npy", good[:40])
    write("bad_truncated_data.npy", good[:-5])
    write("bad_shape_lies.npy",
          raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", np.arange(8, dtype="<f4").tobytes()))
    write("bad_version.npy", b"\x93NUMPY\x04\x00" + good[8:])
    save("bad_object.npy", np.array([{"a": 1}, None], dtype=object))
    save("bad_structured.npy", np.zeros(3, dtype=[("x", "<f4"), ("y", "<i4")]))
    save("bad_complex.npy", np.zeros(3, dtype=np.complex64))
    save("bad_datetime.npy", np.array(["2020-09-20"], dtype="datetime64[s]"))
    write("bad_dict_syntax.npy",
          raw_npy("{'descr': '<f4' 'fortran_order': False, 'shape': (2,), }", b"\0" * 8))
    write("bad_not_a_dict.npy", raw_npy("['<f4', False, (2,)]", b"\0" * 8))
    write("bad_missing_key.npy", raw_npy("{'descr': '<f4', 'shape': (2,), }", b"\0" * 8))
    write("bad_extra_key.npy",
          raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'order': 'C', }", b"\0" * 8))
    write("bad_fortran_type.npy", raw_npy("{'descr': '<f4', 'fortran_order': 0, 'shape': (2,), }", b"\0" * 8))
    write("bad_negative_dim.npy", raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (-1, 3), }"))
    write("bad_zero_width.npy", raw_npy("{'descr': '|S0', 'fortran_order': False, 'shape': (2,), }"))
    write("bad_v3_utf8.npy",
          raw_npy(b"{'descr': '<f4\xff', 'fortran_order': False, 'shape': (2,), }", b"\0" * 8, version=(3, 0)))
    write("bad_shape_overflow.npy",
          raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296, 4), }"))
    write("bad_absurd_size.npy",
          raw_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (1099511627776,), }"))
    write("bad_header_len.npy",
          raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", b"\0" * 8, version=(2, 0),
                  length=0x7FFFFFF0))
    write("bad_too_many_dims.npy",
          raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (%s), }" % ("1, " * 33), b"\0" * 4))

    write("bad_empty.npz", b"")
    write("bad_not_zip.npz", good)
    with open(os.path.join(HERE, "savez_stored.npz"), "rb") as f:
        stored = f.read()
    write("bad_truncated.npz", stored[: len(stored) * 6 // 10])

    # One archive, four members: a good one, a text file, a corrupted payload (CRC mismatch), a lying header.
    marker = np.full(16, 7.25, dtype="<f8")  # payload bytes unique within the archive
    corrupt_npy = io.BytesIO()
    npformat.write_array(corrupt_npy, marker)
    lies = raw_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (100,), }", np.zeros(4, "<f4").tobytes())
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as z:
        for name, data in [("good.npy", good), ("notes.txt", b"posewatch io fixture: not an npy member\n"),
                           ("corrupt.npy", corrupt_npy.getvalue()), ("lies.npy", lies)]:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            z.writestr(info, data)
    archive = bytearray(buf.getvalue())
    where = bytes(archive).find(marker.tobytes())
    assert where > 0 and bytes(archive).count(marker.tobytes()) == 1
    archive[where + 3] ^= 0x55
    write("bad_members.npz", bytes(archive))


# ----------------------------------------------------------------------------------------------------------
# Verification of the C++-written reference archives (the contents mirror tests/io/reference_arrays.h).

def reference_expected():
    return {
        "positions": numeric("float32"),
        "indices": numeric("int64"),
        "ids": numeric("int32", (3, 2)),
        "mask": numeric("bool", (5,)),
        "pixels": numeric("uint8", (2, 2, 2)),
        "score": np.array(value("float64", 3), dtype=np.float64),
        "empty": np.zeros((0, 3), dtype=np.float32),
        "names": np.array(UNICODE_WORDS, dtype="<U6"),
        "tags": np.array([bytes_word(i) for i in range(6)], dtype="S7"),
    }


def verify_reference(path, compressed):
    expected = reference_expected()
    problems = []
    with zipfile.ZipFile(path) as z:
        if z.testzip() is not None:
            problems.append("CRC mismatch in %s" % z.testzip())
        infos = z.infolist()
        names = [i.filename for i in infos]
        if names != [k + ".npy" for k in expected]:
            problems.append("member names/order %r" % names)
        for info in infos:
            method = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
            if info.compress_type != method:
                problems.append("%s: compression method %d" % (info.filename, info.compress_type))
            if info.date_time != (1980, 1, 1, 0, 0, 0):
                problems.append("%s: timestamp %r" % (info.filename, info.date_time))
            member = z.read(info)
            arr = np.load(io.BytesIO(member), allow_pickle=False)
            key = info.filename[:-4]
            want = expected.get(key)
            if want is None:
                continue
            if arr.dtype.str != want.dtype.str or arr.shape != want.shape or not np.array_equal(arr, want):
                problems.append("%s: got %s %r, want %s %r" % (key, arr.dtype.str, arr.shape, want.dtype.str,
                                                               want.shape))
            ours = io.BytesIO()
            npformat.write_array(ours, want)
            if member != ours.getvalue():
                problems.append("%s: member bytes differ from numpy's own serialisation" % key)
    with np.load(path) as npz:  # the public entry point, as users call it
        if list(npz.keys()) != list(expected):
            problems.append("np.load keys %r" % list(npz.keys()))
    return problems


def run_cpp_tool(tool):
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([tool, tmp], check=True)
        ok = True
        for name, compressed in [("cpp_reference_stored.npz", False), ("cpp_reference_compressed.npz", True)]:
            problems = verify_reference(os.path.join(tmp, name), compressed)
            for p in problems:
                print("%s: %s" % (name, p), file=sys.stderr)
            ok = ok and not problems
        if not ok:
            sys.exit("C++ writer output failed numpy verification; reference archives NOT updated")
        for name in ["cpp_reference_stored.npz", "cpp_reference_compressed.npz"]:
            with open(os.path.join(tmp, name), "rb") as f:
                write(name, f.read())
        print("numpy verified and committed-ready: cpp_reference_stored.npz, cpp_reference_compressed.npz")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cpp-tool", help="path to the built io_make_reference program")
    parser.add_argument("--verify-only", action="store_true",
                        help="only verify the committed cpp_reference_*.npz with numpy")
    args = parser.parse_args()
    if args.verify_only:
        bad = verify_reference(os.path.join(HERE, "cpp_reference_stored.npz"), False) + \
            verify_reference(os.path.join(HERE, "cpp_reference_compressed.npz"), True)
        for p in bad:
            print(p, file=sys.stderr)
        sys.exit(1 if bad else 0)
    np.random.seed(SEED)
    make_valid()
    make_malformed()
    if args.cpp_tool:
        run_cpp_tool(args.cpp_tool)


if __name__ == "__main__":
    main()
