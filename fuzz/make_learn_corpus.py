#!/usr/bin/env python3
"""fuzz/corpus/learn_models/: the learn_models harness's committed inputs, one per bug found.

    build-fuzz/fuzz/fuzz_learn_models_seeds build-fuzz/seeds/learn_models   # (scripts/run-fuzz.sh does this)
    python3 fuzz/make_learn_corpus.py build-fuzz/seeds/learn_models fuzz/corpus/learn_models

Each input is a generated seed (fuzz/learn_models_seeds.cc) with one same-length substitution in its metadata or
state JSON (an unchanged length keeps the pickled string valid), and the record's CRC-32 rewritten in its data
descriptor and the central directory, so that the input passes io::VerifyZipArchive and reaches the JSON. A JSON field of the wrong type (`"format": 5`) made nlohmann's value() throw out of the loaders; a float
beyond an integer's range (`1e300`) was converted with an undefined cast. All six crashed the harness before
src/learn/nn/json_fields.h; each must now load as kDataLoss.

hmr_corrupt_code_record_libtorch_segv is not made here: it is the harness's own find (a posewatch-hmr archive
with `__parameters__` changed to `__phrameters__` in its TorchScript code record and one byte of data.pkl
changed, the CRC-32s left as they were), on which LibTorch's TorchScript parser segfaulted; io::VerifyZipArchive
now refuses it before LibTorch reads it.
"""
import io
import os
import struct
import sys
import zipfile
import zlib

seeds, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
def fix_crcs(data):
    """Rewrites each stored record's CRC-32 (data descriptor and central directory) to match its bytes."""
    z = zipfile.ZipFile(io.BytesIO(data))
    buf = bytearray(data)
    for info in z.infolist():
        if info.compress_type != zipfile.ZIP_STORED:
            continue  # the substitutions are in stored records (data.pkl); a deflated one keeps its CRC
        h = info.header_offset
        name_len, extra_len = struct.unpack('<HH', buf[h + 26:h + 30])
        start = h + 30 + name_len + extra_len
        crc = struct.pack('<I', zlib.crc32(bytes(buf[start:start + info.compress_size])))
        old = struct.pack('<I', info.CRC)
        desc = start + info.compress_size
        if buf[desc:desc + 4] == b'PK\x07\x08' and buf[desc + 4:desc + 8] == old:
            buf[desc + 4:desc + 8] = crc
        elif buf[h + 14:h + 18] == old:
            buf[h + 14:h + 18] = crc
        pos = data.find(b'PK\x01\x02')
        while pos != -1:
            n = struct.unpack('<H', buf[pos + 28:pos + 30])[0]
            if bytes(buf[pos + 46:pos + 46 + n]) == info.filename.encode():
                buf[pos + 16:pos + 20] = crc
                break
            pos = data.find(b'PK\x01\x02', pos + 4)
    return bytes(buf)


def sub(src, name, old, new):
    assert len(old) == len(new), (old, new)
    b = open(os.path.join(seeds, src), 'rb').read()
    assert b.count(old) == 1, (src, old, b.count(old))
    b = b.replace(old, new)
    open(os.path.join(out, name), 'wb').write(b[:1] + fix_crcs(b[1:]))
sub('atom_meta_only.bin', 'atom_format_number', b'"format":"posewatch-atom"', b'"format":5' + b' ' * 15)
sub('atom_meta_only.bin', 'atom_input_size_1e300', b'"input_size":32,"use_joints":true', b'"input_size":1e300,"use_joints":1')
sub('seg_meta_only.bin', 'seg_format_number', b'"format":"posewatch-segmenter"', b'"format":5' + b' ' * 20)
sub('hmr_meta_only.bin', 'hmr_format_number', b'"format":"posewatch-hmr-1"', b'"format":5' + b' ' * 16)
sub('ckpt.bin', 'ckpt_format_number', b'"format":"posewatch-fuzz-checkpoint"', b'"format":5' + b' ' * 26)
sub('ckpt.bin', 'ckpt_best_tensors_1e300', b'"best_tensors":2,"epoch":1', b'"best_tensors":1e300,"e":1')
print('\n'.join(sorted(os.listdir(out))))
