#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpora (tests/fuzz/corpus/TARGET/*): small
valid files of each format the readers take, and a few near-valid ones.
Deterministic; the files it writes are committed. Usage:
    python3 tests/fuzz/make_seed_corpus.py [CORPUS_DIR]
"""
import json
import math
import os
import struct
import sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "corpus")
POINTS = [(1.0, 2.0, 3.0, 0.5), (-1.5, 0.25, 4.0, 1.0), (0.0, -2.0, 1.0, 0.0)]


def put(target, name, data):
    os.makedirs(os.path.join(root, target), exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(root, target, name), "wb") as f:
        f.write(data)


# --- PCD ---
def pcd_header(fields, sizes, types, counts, n, data, version="0.7", width=None, height=1):
    width = n if width is None else width
    lines = ["# .PCD v%s - Point Cloud Data file format" % version, "VERSION %s" % version,
             "FIELDS " + " ".join(fields), "SIZE " + " ".join(map(str, sizes)),
             "TYPE " + " ".join(types), "COUNT " + " ".join(map(str, counts)),
             "WIDTH %d" % width, "HEIGHT %d" % height]
    if version == "0.7":
        lines.append("VIEWPOINT 0 0 0 1 0 0 0")
    lines += ["POINTS %d" % n, "DATA " + data]
    return "\n".join(lines) + "\n"


xyzi = (["x", "y", "z", "intensity"], [4] * 4, ["F"] * 4, [1] * 4)
put("scan_pcd", "ascii_xyzi.pcd", pcd_header(*xyzi, len(POINTS), "ascii") +
    "".join("%g %g %g %g\n" % p for p in POINTS))
put("scan_pcd", "binary_xyzi.pcd", pcd_header(*xyzi, len(POINTS), "binary").encode() +
    b"".join(struct.pack("<4f", *p) for p in POINTS))
put("scan_pcd", "ascii_xyz_v06_organised.pcd",
    pcd_header(["x", "y", "z"], [4] * 3, ["F"] * 3, [1] * 3, 4, "ascii", "0.6", 2, 2) +
    "1 2 3\n4 5 6\nnan nan nan\n7 8 9\n")
put("scan_pcd", "binary_double_rgb_count.pcd",
    pcd_header(["x", "y", "z", "rgb", "normal"], [8, 8, 8, 4, 4], ["F", "F", "F", "U", "F"],
               [1, 1, 1, 1, 3], 2, "binary").encode() +
    b"".join(struct.pack("<3dI3f", p[0], p[1], p[2], 0xff00ff, 0, 0, 1) for p in POINTS[:2]))
put("scan_pcd", "binary_uint8_int16.pcd",
    pcd_header(["intensity", "x", "y", "z", "ring"], [1, 4, 4, 4, 2], ["U", "F", "F", "F", "I"],
               [1] * 5, 2, "binary").encode() +
    b"".join(struct.pack("<B3fh", 7, *p[:3], -3) for p in POINTS[:2]))
put("scan_pcd", "compressed_unsupported.pcd", pcd_header(*xyzi, 1, "binary_compressed"))

# --- PLY ---
def ply(fmt, elements):
    lines = ["ply", "format %s 1.0" % fmt, "comment fuzz seed"]
    for name, count, props in elements:
        lines.append("element %s %d" % (name, count))
        lines += ["property " + p for p in props]
    lines.append("end_header")
    return "\n".join(lines) + "\n"


vertex = ("vertex", len(POINTS), ["float x", "float y", "float z", "float intensity"])
put("scan_ply", "ascii_xyzi.ply", ply("ascii", [vertex]) +
    "".join("%g %g %g %g\n" % p for p in POINTS))
put("scan_ply", "binary_xyzi.ply", ply("binary_little_endian", [vertex]).encode() +
    b"".join(struct.pack("<4f", *p) for p in POINTS))
put("scan_ply", "binary_double_with_faces.ply",
    ply("binary_little_endian",
        [("vertex", 3, ["double x", "double y", "double z", "uchar red"]),
         ("face", 1, ["list uchar int vertex_indices"])]).encode() +
    b"".join(struct.pack("<3dB", *p[:3], 9) for p in POINTS) + struct.pack("<B3i", 3, 0, 1, 2))
put("scan_ply", "ascii_camera_element_first.ply",
    ply("ascii", [("camera", 1, ["float view_px"]),
                  ("vertex", 2, ["float x", "float y", "float z"])]) + "1.5\n1 2 3\n4 5 6\n")
put("scan_ply", "big_endian_unsupported.ply", ply("binary_big_endian", [vertex]))

# --- KITTI ---
put("scan_kitti", "three_points.bin", b"".join(struct.pack("<4f", *p) for p in POINTS))
put("scan_kitti", "with_nan.bin", struct.pack("<4f", float("nan"), 0, 0, 0) +
    struct.pack("<4f", *POINTS[0]))
put("scan_kitti", "truncated.bin", struct.pack("<4f", *POINTS[0])[:10])

# --- rig.json ---
opencv = [77.25, 77.25, 32.0, 32.0, -0.04, 0.01, 0.0005, -0.0005]
stereo = [{"cameras": [
    {"image_prefix": "left/", "ref_sensor": True, "camera_model_name": "OPENCV",
     "camera_params": opencv},
    {"image_prefix": "right/", "cam_from_rig_rotation": [1, 0, 0, 0],
     "cam_from_rig_translation": [-0.4, 0, 0], "camera_model_name": "OPENCV",
     "camera_params": opencv}],
    "lidar": {"lidar_from_rig_rotation": [0.5, -0.5, 0.5, -0.5],
              "lidar_from_rig_translation": [0.0, -0.08, -0.27]}}]
put("rig_config", "stereo_lidar.json", json.dumps(stereo, indent=1))
plain = [{"cameras": [
    {"image_prefix": "image_2/", "ref_sensor": True},
    {"image_prefix": "image_3/", "cam_from_rig_rotation": [1, 0, 0, 0],
     "cam_from_rig_translation": [-0.54, 0, 0]}]}]
put("rig_config", "stereo_no_intrinsics.json", json.dumps(plain))
pinhole = json.loads(json.dumps(plain))
for cam in pinhole[0]["cameras"]:
    cam["camera_model_name"] = "PINHOLE"
    cam["camera_params"] = [718.856, 718.856, 607.19, 185.21]
put("rig_config", "kitti_pinhole.json", json.dumps(pinhole))
put("rig_config", "lidar_empty.json", json.dumps([dict(stereo[0], lidar={})]))

# --- CSV ---
header = "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz\n"
c, s = math.cos(0.05), math.sin(0.05)
put("csv", "motions.csv", header +
    "000000,000001,4-view,120,97,%.17g,0,%.17g,0,0.98,0.01,-0.02\n" % (c, s) +
    "000001,000002,3-view,80,61,1,0,0,0,1.01,0,0.03\r\n\n")
put("csv", "motions_bad_quaternion.csv", header + "a,b,4-view,1,1,2,0,0,0,0,0,0\n")
put("csv", "two_columns.csv", "a,b\n1,2.5\n3,-1e3\n")

# --- database rows: table byte, int64 rows, int64 cols, int32 aux, blobs ---
def row(table, rows, cols, aux, *blobs):
    out = struct.pack("<Bqqi", table, rows, cols, aux)
    for blob in blobs[:-1]:
        out += struct.pack("<H", len(blob)) + blob
    return out + (blobs[-1] if blobs else b"")


put("database_blob", "keypoints_6col.bin",
    row(0, 2, 6, 0, struct.pack("<12f", 1, 2, 1, 0, 0, 1, 3, 4, 2, 0, 0, 2)))
put("database_blob", "keypoints_2col.bin", row(0, 2, 2, 1, struct.pack("<4f", 1, 2, 3, 4)))
put("database_blob", "descriptors.bin", row(1, 2, 128, 0, bytes(range(256))))
put("database_blob", "matches.bin", row(2, 2, 2, 0, struct.pack("<4I", 0, 1, 1, 0)))
identity = struct.pack("<9d", 1, 0, 0, 0, 1, 0, 0, 0, 1)
put("database_blob", "two_view_geometry.bin",
    row(3, 1, 2, 2, identity, identity, identity, struct.pack("<4d", 1, 0, 0, 0),
        struct.pack("<3d", -0.4, 0, 0), struct.pack("<2I", 0, 1)))
put("database_blob", "two_view_geometry_null_blobs.bin", row(3, 0, 2, 0, b"", b"", b"", b"", b"", b""))
put("database_blob", "camera_pinhole.bin", row(4, 640, 480, 1, struct.pack("<4d", 500, 500, 320, 240)))

# --- sparse model (COLMAP's formats) ---
cameras = [(1, 1, 64, 64, [77.0, 77.0, 32.0, 32.0]), (2, 0, 64, 64, [77.0, 32.0, 32.0])]
images = [(1, (1, 0, 0, 0), (0, 0, 0), 1, "left/000000.png", [(10.5, 20.5, 1), (30, 40, -1)]),
          (2, (0.99, 0.1, 0, 0), (-0.4, 0, 0), 2, "right/000000.png", [(12.5, 21.5, 1)])]
points = [(1, (0.1, 0.2, 4.0), (200, 100, 50), 0.5, [(1, 0), (2, 0)])]


def cameras_bin():
    out = struct.pack("<Q", len(cameras))
    for cid, model, w, h, params in cameras:
        out += struct.pack("<iiQQ", cid, model, w, h) + struct.pack("<%dd" % len(params), *params)
    return out


def images_bin():
    out = struct.pack("<Q", len(images))
    for iid, q, t, cid, name, pts in images:
        qn = math.sqrt(sum(v * v for v in q))
        out += struct.pack("<I4d3dI", iid, *(v / qn for v in q), *t, cid) + name.encode() + b"\0"
        out += struct.pack("<Q", len(pts))
        for x, y, pid in pts:
            out += struct.pack("<ddQ", x, y, pid if pid >= 0 else 2**64 - 1)
    return out


def points_bin():
    out = struct.pack("<Q", len(points))
    for pid, xyz, rgb, err, track in points:
        out += struct.pack("<Q3d3Bd", pid, *xyz, *rgb, err) + struct.pack("<Q", len(track))
        for iid, k in track:
            out += struct.pack("<II", iid, k)
    return out


names = {0: "SIMPLE_PINHOLE", 1: "PINHOLE"}
cameras_txt = "# Camera list\n" + "".join(
    "%d %s %d %d %s\n" % (cid, names[m], w, h, " ".join("%g" % p for p in params))
    for cid, m, w, h, params in cameras)
images_txt = "# Image list\n" + "".join(
    "%d %s %s %d %s\n%s\n" % (iid, " ".join("%g" % v for v in q), " ".join("%g" % v for v in t),
                              cid, name, " ".join("%g %g %d" % p for p in pts))
    for iid, q, t, cid, name, pts in images)
points_txt = "# 3D point list\n" + "".join(
    "%d %s %s %g %s\n" % (pid, " ".join("%g" % v for v in xyz), " ".join(map(str, rgb)), err,
                          " ".join("%d %d" % tk for tk in track))
    for pid, xyz, rgb, err, track in points)
singles = [cameras_bin(), images_bin(), points_bin(), cameras_txt.encode(), images_txt.encode(),
           points_txt.encode()]
for k, data in enumerate(singles):
    put("sparse_model", "file%d.bin" % k, bytes([k]) + data)
for which, files in ((6, singles[:3]), (7, singles[3:])):
    put("sparse_model", "folder%d.bin" % which,
        bytes([which]) + struct.pack("<HH", len(files[0]), len(files[1])) + b"".join(files))
