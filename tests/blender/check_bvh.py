"""Loads a BVH written by ggflow into Blender (the `bpy` module) and checks it against ggflow's
own reading of the file: same bones, same frame count and rate, and every joint at the same
place on sampled frames (Blender's importer converts Y-up to Z-up).

usage: python check_bvh.py FILE.bvh   (exit status 1 when a check fails)
"""
import math
import sys

import bpy
import numpy as np


def parse(path):
    lines = open(path).read().split("\n")
    joints, stack, i, channels = [], [], 0, 0
    while not lines[i].strip().startswith("MOTION"):
        t = lines[i].split()
        if t and t[0] in ("ROOT", "JOINT", "End"):
            end = t[0] == "End"
            joints.append({"name": None if end else t[1], "parent": stack[-1] if stack else None, "ch": [], "first": channels, "end": end})
        elif t and t[0] == "{":
            stack.append(len(joints) - 1)
        elif t and t[0] == "}":
            stack.pop()
        elif t and t[0] == "OFFSET":
            joints[stack[-1]]["off"] = np.array(list(map(float, t[1:4])))
        elif t and t[0] == "CHANNELS":
            joints[stack[-1]]["ch"] = t[2:]
            channels += int(t[1])
        i += 1
    frames = int(lines[i + 1].split()[1])
    frame_time = float(lines[i + 2].split()[2])
    data = np.array([list(map(float, l.split())) for l in lines[i + 3 : i + 3 + frames]])
    return joints, data, frame_time


def rotation(axis, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def forward_kinematics(joints, frame):
    positions, rotations = [None] * len(joints), [None] * len(joints)
    for k, j in enumerate(joints):
        offset, local = j["off"].copy(), np.eye(3)
        for q, channel in enumerate(j["ch"]):
            value = frame[j["first"] + q]
            if "position" in channel:
                offset["XYZ".index(channel[0])] = value
            else:
                local = local @ rotation(channel[0], value)
        if j["parent"] is None:
            positions[k], rotations[k] = offset, local
        else:
            p = j["parent"]
            positions[k], rotations[k] = positions[p] + rotations[p] @ offset, rotations[p] @ local
    return positions


path = sys.argv[1]
joints, data, frame_time = parse(path)
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, frame_start=1, use_fps_scale=False, update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE", axis_forward="-Z", axis_up="Y")
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
names = sorted(j["name"] for j in joints if not j["end"])
bones = sorted(b.name for b in armature.data.bones)
first, last = armature.animation_data.action.frame_range
fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
worst = 0.0
for f in range(0, len(data), max(1, len(data) // 40)):
    bpy.context.scene.frame_set(f + 1)
    positions = forward_kinematics(joints, data[f])
    for k, j in enumerate(joints):
        if not j["end"]:
            head = armature.matrix_world @ armature.pose.bones[j["name"]].head
            x, y, z = positions[k]
            worst = max(worst, float(np.abs(np.array(head) - np.array([x, -z, y])).max()))
checks = [
    (f"bones: {len(bones)}, the file's joints: {len(names)}, same names", bones == names),
    (f"frames: file {len(data)}, Blender action {first:.0f}-{last:.0f}", (first, last) == (1, len(data))),
    (f"frame rate: file {1 / frame_time:.6f}, Blender scene {fps:.6f}", abs(fps - 1 / frame_time) < 1e-3),
    (f"largest joint position difference, Blender vs ggflow's forward kinematics: {worst:.2e} (file units)", worst < 1e-3),
]
print(f"Blender {bpy.app.version_string}: {path}")
for text, ok in checks:
    print(("ok    " if ok else "FAIL  ") + text)
sys.exit(0 if all(ok for _, ok in checks) else 1)
