#!/usr/bin/env python3
"""Seed corpora for the fuzz targets: small valid inputs, synthetic or from the project's own
files (graphs/*.ron, tests/fixtures), written to fuzz/corpus/TARGET/ (git-ignored).

    python3 fuzz/seeds.py [--ggflow BIN] [--shared DIR]

--ggflow: a built `ggflow` binary, used to make real model files (a gesture database, a phase
model) from the project's own fixture take; without it those seeds are skipped.
--shared: the shared research data folder; when given, a few of its files (cut short) are
added as seeds. They stay in the git-ignored corpus: never commit them.

Standard library only; the same call writes the same files (idempotent).
"""

import argparse
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CORPUS = os.path.join(HERE, "corpus")


def put(target, name, data):
    d = os.path.join(CORPUS, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


# ------------------------------------------------------------------ WAV

def chunk(cid, body, pad=True):
    out = cid + struct.pack("<I", len(body)) + body
    if pad and len(body) % 2:
        out += b"\0"
    return out


def fmt_body(tag, ch, rate, bits, extensible_sub=None, valid=None, cb=True):
    align = ch * bits // 8
    body = struct.pack("<HHIIHH", tag, ch, rate, rate * align, align, bits)
    if extensible_sub is not None:
        guid = struct.pack("<H", extensible_sub) + bytes(
            [0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71])
        body += struct.pack("<HHI", 22, valid or bits, 3 if ch == 2 else 4) + guid
    elif cb:
        body += struct.pack("<H", 0)
    return body


def samples(fmt, n, ch):
    out = b""
    for i in range(n):
        x = 0.5 * math.sin(2 * math.pi * 440 * i / 8000)
        for _ in range(ch):
            if fmt == "u8":
                out += struct.pack("<B", int(128 + 127 * x))
            elif fmt == "s16":
                out += struct.pack("<h", int(32767 * x))
            elif fmt == "s24":
                out += struct.pack("<i", int(8388607 * x))[:3]
            elif fmt == "s32":
                out += struct.pack("<i", int(2147483647 * x))
            elif fmt == "f32":
                out += struct.pack("<f", x)
            elif fmt == "f64":
                out += struct.pack("<d", x)
    return out


def riff(chunks, form=b"WAVE", size=None, magic=b"RIFF"):
    body = form + b"".join(chunks)
    return magic + struct.pack("<I", len(body) if size is None else size) + body


def wav_seeds():
    kinds = [("u8", 1, 8), ("s16", 1, 16), ("s24", 3, 24), ("s32", 1, 32), ("f32", 3, 32), ("f64", 3, 64)]
    for fmt, tag, bits in kinds:
        for ch in (1, 2):
            data = samples(fmt, 24, ch)
            put("wav", f"{fmt}_{ch}ch.wav", riff([chunk(b"fmt ", fmt_body(tag, ch, 8000, bits)), chunk(b"data", data)]))
    put("wav", "extensible_s24_in_32.wav", riff([
        chunk(b"fmt ", fmt_body(0xFFFE, 2, 16000, 32, extensible_sub=1, valid=24)),
        chunk(b"data", samples("s32", 16, 2))]))
    put("wav", "extensible_float.wav", riff([
        chunk(b"fmt ", fmt_body(0xFFFE, 1, 16000, 32, extensible_sub=3)), chunk(b"data", samples("f32", 16, 1))]))
    put("wav", "float_fmt16.wav", riff([
        chunk(b"fmt ", fmt_body(3, 1, 16000, 32, cb=False)), chunk(b"data", samples("f32", 16, 1))]))
    s16 = samples("s16", 16, 1)
    put("wav", "odd_list_chunk.wav", riff([
        chunk(b"fmt ", fmt_body(1, 1, 16000, 16)), chunk(b"LIST", b"INFOISFT\x03\0\0\0ab\0"), chunk(b"data", s16)]))
    put("wav", "odd_chunk_no_pad.wav", riff([
        chunk(b"fmt ", fmt_body(1, 1, 16000, 16)), chunk(b"JUNK", b"abc", pad=False), chunk(b"data", s16)]))
    put("wav", "data_before_fmt.wav", riff([chunk(b"data", s16), chunk(b"fmt ", fmt_body(1, 1, 16000, 16))]))
    put("wav", "streamed_length.wav", riff([
        chunk(b"fmt ", fmt_body(1, 1, 16000, 16)), b"data" + struct.pack("<I", 0xFFFFFFFF) + s16], size=0xFFFFFFFF))
    put("wav", "truncated.wav", riff([chunk(b"fmt ", fmt_body(1, 1, 16000, 16)), chunk(b"data", s16)])[:-7])
    put("wav", "u8_odd_data.wav", riff([chunk(b"fmt ", fmt_body(1, 1, 11025, 8)), chunk(b"data", samples("u8", 5, 1))]))
    put("wav", "unusual_rate.wav", riff([chunk(b"fmt ", fmt_body(1, 1, 200000, 16)), chunk(b"data", s16)]))
    put("wav", "adpcm.wav", riff([chunk(b"fmt ", fmt_body(2, 1, 8000, 4)), chunk(b"data", b"\0" * 16)]))
    ds64 = struct.pack("<QQQI", 0, len(s16), 16, 0)
    put("wav", "rf64.wav", riff([chunk(b"ds64", ds64), chunk(b"fmt ", fmt_body(1, 1, 16000, 16)),
                                 b"data" + struct.pack("<I", 0xFFFFFFFF) + s16], size=0xFFFFFFFF, magic=b"RF64"))
    put("wav", "mp3_named_wav.wav", b"ID3\x04\0\0\0\0\0\x10" + b"\xff\xfb\x90\x64" + b"\0" * 16)
    put("wav", "flac.wav", b"fLaC\0\0\0\x22" + b"\0" * 34)
    put("wav", "text.wav", b"hello, this is not audio\n")


# ------------------------------------------------------------------ BVH

def bvh_text(order="Zrotation Xrotation Yrotation", frames=3, end_site=True, fps=30):
    chans = f"CHANNELS 3 {order}"
    end = "End Site\n{\nOFFSET 0 5 0\n}\n" if end_site else ""
    h = ("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition " + order + "\n"
         "\tJOINT Spine\n\t{\n\t\tOFFSET 0 10 0\n\t\t" + chans + "\n"
         "\t\tJOINT Left Arm\n\t\t{\n\t\t\tOFFSET 15 0 0\n\t\t\t" + chans + "\n\t\t\t" + end + "\t\t}\n"
         "\t\tJOINT RightArm\n\t\t{\n\t\t\tOFFSET -15 0 0\n\t\t\t" + chans + "\n\t\t\t" + end + "\t\t}\n"
         "\t}\n}\n")
    rows = []
    for f in range(frames):
        vals = [0.1 * f, 90.0, 0.0] + [float((f * 7 + k * 3) % 40 - 20) for k in range(12)]
        rows.append(" ".join(f"{v:g}" for v in vals))
    return h + f"MOTION\nFrames: {frames}\nFrame Time: {1 / fps:.6f}\n" + "\n".join(rows) + "\n"


def cut_bvh(text, keep):
    """The hierarchy of a BVH with its first `keep` frames and a matching `Frames:` line."""
    head, _, motion = text.partition("MOTION")
    lines = [l for l in motion.splitlines() if l.strip()]
    frames = [l for l in lines if not l.lower().startswith(("frames:", "frame time:"))][:keep]
    ft = next((l for l in lines if l.lower().startswith("frame time:")), "Frame Time: 0.033333")
    return head + f"MOTION\nFrames: {len(frames)}\n{ft}\n" + "\n".join(frames) + "\n"


def bvh_seeds():
    put("bvh", "small.bvh", bvh_text())
    put("bvh", "xyz_order.bvh", bvh_text("Xrotation Yrotation Zrotation", frames=2, end_site=False, fps=120))
    put("bvh", "bom_crlf.bvh", "\ufeff" + bvh_text(frames=1).replace("\n", "\r\n"))
    put("bvh", "zero_frames.bvh", bvh_text(frames=0))
    put("bvh", "root_only.bvh", "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\n"
        "MOTION\nFrame Time: 0.04\nFrames: 2\n1 2 3\n4 5 6\n")
    for name in ("arctic_a0007.bvh", "librivox_0870.bvh"):
        p = os.path.join(ROOT, "tests", "fixtures", "offline", name)
        if os.path.exists(p):
            put("bvh", "fixture_" + name, cut_bvh(open(p).read(), 2))


# ------------------------------------------------------------------ graphs

def graph_seeds():
    gdir = os.path.join(ROOT, "graphs")
    for name in sorted(os.listdir(gdir)):
        if name.endswith(".ron"):
            shutil.copy(os.path.join(gdir, name), os.path.join(CORPUS, "graph", name))
    put("graph", "tiny.ron", 'Graph(args: [input, output: "o.csv"], nodes: [\n'
        '  (id: "src", kind: "wav_source", params: (path: "$input")),\n'
        '  (id: "out", kind: "csv_sink", params: (path: "$output")),\n],\n'
        'edges: [("src.audio", "out.in", DropOldest(8))])\n')
    put("graph", "syntax.ron", "Graph(nodes: [(id: \"a\", kind: 'x', params: {\"k\": [1, 2.5e3, -0x1F, true, None, Some(\"s\\u{41}\")]})], edges: [])\n")


# ------------------------------------------------------------------ labels

UCI_HEADER = "lhx,lhy,lhz,rhx,rhy,rhz,hx,hy,hz,sx,sy,sz,lwx,lwy,lwz,rwx,rwy,rwz,timestamp,phase"


def uci_text(rows=60):
    phases = ["Rest"] * 10 + ["Preparation"] * 10 + ["Stroke"] * 15 + ["Hold"] * 10 + ["Retraction"] * 10 + ["Rest"] * 5
    out = [UCI_HEADER]
    ts = 5759980
    for i in range(rows):
        a = 0.3 * math.sin(i / 6)
        v = [5.3 + a, 4.3, 1.5, 5.2 - a, 4.3, 1.5, 5.0, 1.6, 1.78, 5.06, 4.23, 1.77, 4.97 + a, 4.3, 1.56, 5.5 - a, 4.37, 1.55]
        out.append(",".join(f"{x:.6f}" for x in v) + f",{ts},{phases[i % len(phases)]}")
        ts += 33 if (ts % 100000) < 59000 else 100000 - 59000 + 33  # crosses the minute
    return "\n".join(out) + "\n"


def eaf_text():
    return """<?xml version="1.0" encoding="UTF-8"?>
<ANNOTATION_DOCUMENT AUTHOR="" DATE="2024-01-01T00:00:00+00:00" FORMAT="3.0" VERSION="3.0">
 <HEADER MEDIA_FILE="" TIME_UNITS="milliseconds"/>
 <TIME_ORDER>
  <TIME_SLOT TIME_SLOT_ID="ts1" TIME_VALUE="0"/>
  <TIME_SLOT TIME_SLOT_ID="ts2" TIME_VALUE="400"/>
  <TIME_SLOT TIME_SLOT_ID="ts3" TIME_VALUE="900"/>
  <TIME_SLOT TIME_SLOT_ID="ts4"/>
 </TIME_ORDER>
 <TIER LINGUISTIC_TYPE_REF="default" TIER_ID="phases">
  <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a1" TIME_SLOT_REF1="ts1" TIME_SLOT_REF2="ts2"><ANNOTATION_VALUE>preparation</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>
  <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a2" TIME_SLOT_REF1="ts2" TIME_SLOT_REF2="ts3"><ANNOTATION_VALUE>stroke &amp; &#x41;</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>
 </TIER>
 <TIER LINGUISTIC_TYPE_REF="ref" PARENT_REF="phases" TIER_ID="notes">
  <ANNOTATION><REF_ANNOTATION ANNOTATION_ID="a3" ANNOTATION_REF="a2"><ANNOTATION_VALUE>beat</ANNOTATION_VALUE></REF_ANNOTATION></ANNOTATION>
 </TIER>
 <!-- a comment -->
 <LINGUISTIC_TYPE LINGUISTIC_TYPE_ID="default" TIME_ALIGNABLE="true"/>
</ANNOTATION_DOCUMENT>
"""


def label_seeds():
    put("labels", "intervals.csv", "start,end,label\n0,0.4,preparation\n0.4,0.9,stroke\n0.9,1.2,hold\n1.2,1.5,retraction\n")
    put("labels", "elan_export.tsv", "# exported\n0.000\t0.400\tpreparation\textra\n0.400\t0.900\t\"stroke\"\n")
    put("labels", "tiny.eaf", eaf_text())
    put("labels", "uci_raw.csv", uci_text())


# ------------------------------------------------------------------ model files

def safetensors_bytes(metadata, tensors):
    """tensors: name -> (dtype, shape, bytes). The checksum is left wrong: the target fixes it."""
    header = {"__metadata__": metadata}
    off = 0
    blobs = []
    for name in sorted(tensors):
        dt, shape, data = tensors[name]
        header[name] = {"dtype": dt, "shape": shape, "data_offsets": [off, off + len(data)]}
        off += len(data)
        blobs.append(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(blobs)


def read_safetensors(data):
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    meta = header.pop("__metadata__", {})
    tensors = {k: (v["dtype"], v["shape"], data[8 + n + v["data_offsets"][0]:8 + n + v["data_offsets"][1]])
               for k, v in header.items()}
    return meta, tensors


def model_seeds(ggflow):
    meta = {"format": "ggflow-gesture-db", "version": "4", "checksum": "0", "checksums": "{}", "takes": "[]"}
    put("model_file", "db_empty.safetensors", safetensors_bytes(meta, {}))
    put("model_file", "param_model_stub.safetensors",
        safetensors_bytes({"format": "ggflow-param-model", "version": "2", "checksum": "0"}, {"w": ("F32", [1], b"\0" * 4)}))
    put("model_file", "phase_model_stub.safetensors",
        safetensors_bytes({"format": "ggflow-phase-model", "version": "1", "checksum": "0", "ggflow_phases": "{}"},
                          {"w": ("F32", [1], b"\0" * 4)}))
    put("model_file", "legacy_phase.safetensors", safetensors_bytes({"ggflow_phases": "{}"}, {}))
    if not ggflow:
        print("seeds: no --ggflow binary; real model files skipped", file=sys.stderr)
        return
    with tempfile.TemporaryDirectory() as tmp:
        take = os.path.join(ROOT, "tests", "fixtures", "offline", "arctic_a0007.bvh")
        db = os.path.join(tmp, "db.safetensors")
        r = subprocess.run([ggflow, "db", "build", take, "-o", db], capture_output=True, text=True)
        if r.returncode == 0:
            data = open(db, "rb").read()
            put("model_file", "db_fixture.safetensors", data)
            # The same database with one stroke, its clips cut to match (take 0's tensors).
            m, t = read_safetensors(data)
            frames = struct.unpack("<qqq", t["take/0/strokes"][2][:24])
            n = frames[1] - frames[0]
            chans = json.loads(t["take/0/info"][2])["num_channels"]
            one = {k: v for k, v in t.items() if k.startswith("take/0/")}
            one.update({"take/0/params": ("F64", [1, 12], t["take/0/params"][2][:96]),
                        "take/0/strokes": ("I64", [1, 3], t["take/0/strokes"][2][:24]),
                        "take/0/wrists": ("F32", [n, 6], t["take/0/wrists"][2][:n * 24]),
                        "take/0/channels": ("F32", [n * chans], t["take/0/channels"][2][:n * chans * 4])})
            m["takes"] = "[0]"
            put("model_file", "db_one_stroke.safetensors", safetensors_bytes(m, one))
        else:
            print("seeds: ggflow db build failed:", r.stderr.strip(), file=sys.stderr)
        # A parameter model: trained (1 epoch) on the fixture take paired with its speech.
        takes = os.path.join(tmp, "takes")
        os.makedirs(takes)
        shutil.copy(os.path.join(ROOT, "tests", "fixtures", "arctic_a0007.wav"), takes)
        shutil.copy(take, takes)
        db2 = os.path.join(tmp, "db2.safetensors")
        pm = os.path.join(tmp, "pm.safetensors")
        r = subprocess.run([ggflow, "db", "build", takes, "-o", db2], capture_output=True, text=True)
        if r.returncode == 0:
            r = subprocess.run([ggflow, "train", takes, "--db", db2, "--epochs", "1", "-o", pm],
                               capture_output=True, text=True, timeout=300)
        if r.returncode == 0:
            put("model_file", "param_model.safetensors", open(pm, "rb").read())
        else:
            print("seeds: ggflow train failed:", r.stderr.strip()[-300:], file=sys.stderr)
        uci = os.path.join(tmp, "s1_raw.csv")
        with open(uci, "w") as f:
            f.write(uci_text(200))
        for task in ("four", "stroke"):
            out = os.path.join(tmp, f"phases_{task}.safetensors")
            r = subprocess.run([ggflow, "train-phases", uci, "--task", task, "--epochs", "1", "-o", out],
                               capture_output=True, text=True, timeout=300)
            if r.returncode == 0:
                put("model_file", f"phases_{task}.safetensors", open(out, "rb").read())
            else:
                print("seeds: ggflow train-phases failed:", r.stderr.strip()[-300:], file=sys.stderr)


# ------------------------------------------------------------------ shared data (local only)

def shared_seeds(shared):
    """A few real files, cut short, into the git-ignored corpus only."""
    def read(*p):
        path = os.path.join(shared, *p)
        return open(path, "rb").read() if os.path.exists(path) else None

    for name in ("test_freebvh.bvh", "test_mocapbank.bvh"):
        b = read("motion", "bvhtoolbox", name)
        if b:
            put("bvh", "shared_" + name, cut_bvh(b.decode("utf-8", "replace"), 2))
    b = read("phases", "elan", "Test_Video.eaf")
    if b:
        put("labels", "shared_Test_Video.eaf", b)
    for name in ("TEST_VIDEO_gestures_found_elan_apexes.csv",):
        b = read("phases", "elan", name)
        if b:
            put("labels", "shared_" + name, b)
    b = read("phases", "uci", "raw", "a1_raw.csv")
    if b:
        put("labels", "shared_a1_raw_head.csv", b"\n".join(b.split(b"\n")[:40]) + b"\n")
    b = read("speech", "beat-scott", "2_scott_0_1_1.wav")
    if b:
        # The 32-bit float file whose fmt chunk lacks cbSize: its header and a few samples.
        put("wav", "shared_float_no_cbsize_head.wav", b[:300])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ggflow")
    ap.add_argument("--shared")
    a = ap.parse_args()
    for t in ("wav", "bvh", "graph", "model_file", "labels"):
        os.makedirs(os.path.join(CORPUS, t), exist_ok=True)
    wav_seeds()
    bvh_seeds()
    graph_seeds()
    label_seeds()
    model_seeds(a.ggflow)
    if a.shared and os.path.isdir(a.shared):
        shared_seeds(a.shared)
    for t in sorted(os.listdir(CORPUS)):
        print(f"seeds: {t}: {len(os.listdir(os.path.join(CORPUS, t)))} files")


if __name__ == "__main__":
    main()
