#!/usr/bin/env python3
"""Rotation and translation-direction errors of the relative poses stored in a COLMAP database
(two_view_geometries with config CALIBRATED and a qvec: varcal's, or colmap's with
--SiftMatching.compute_relative_pose 1) against Middlebury ground truth (a *_par.txt file: per
image K, R, t with x = K [R t] X, i.e. cam_from_world). Standard library only.

Usage: two_view_ground_truth.py DATABASE PAR_FILE [OTHER_DATABASE]
With OTHER_DATABASE, only the pairs that have a pose in both databases (by image names).
DATABASE may instead be a COLMAP text model folder (images.txt): every pair of its images.
"""
import math, os, sqlite3, struct, sys
def mat(v): return [v[0:3], v[3:6], v[6:9]]
def mul(a, b): return [[sum(a[i][k]*b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
def tr(a): return [[a[j][i] for j in range(3)] for i in range(3)]
def q2r(w, x, y, z):
    n = math.sqrt(w*w+x*x+y*y+z*z); w, x, y, z = w/n, x/n, y/n, z/n
    return [[1-2*(y*y+z*z), 2*(x*y-z*w), 2*(x*z+y*w)], [2*(x*y+z*w), 1-2*(x*x+z*z), 2*(y*z-x*w)],
            [2*(x*z-y*w), 2*(y*z+x*w), 1-2*(x*x+y*y)]]
gt = {}
for line in open(sys.argv[2]).read().split('\n')[1:]:
    f = line.split()
    if len(f) >= 22:
        gt[f[0]] = (mat(list(map(float, f[10:19]))), list(map(float, f[19:22])))
def model_pairs(folder):
    """(name1, name2, qvec, tvec) of cam2_from_cam1 for every pair of a text model's images."""
    lines = [l for l in open(folder + '/images.txt') if not l.startswith('#')]
    poses = {}
    for line in lines[::2]:
        f = line.split()
        if len(f) >= 10:
            poses[f[9]] = (q2r(*map(float, f[1:5])), list(map(float, f[5:8])))
    names = sorted(poses)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (r1, t1), (r2, t2) = poses[a], poses[b]
            r = mul(r2, tr(r1)); t = [t2[k] - sum(r[k][m]*t1[m] for m in range(3)) for k in range(3)]
            yield a, b, r, t
def database_pairs(path):
    db = sqlite3.connect(path)
    names = dict(db.execute('select image_id, name from images'))
    for pair_id, qv, tv in db.execute('select pair_id, qvec, tvec from two_view_geometries '
                                      'where config = 2 and qvec is not null'):
        i2 = pair_id % 2147483647; i1 = (pair_id - i2) // 2147483647
        yield names[i1], names[i2], q2r(*struct.unpack('<4d', qv)), list(struct.unpack('<3d', tv))
rot, direction = [], []
only = None
if len(sys.argv) > 3:
    only = {frozenset((a, b)) for a, b, _, _ in database_pairs(sys.argv[3])}
pairs = model_pairs(sys.argv[1]) if os.path.isdir(sys.argv[1]) else database_pairs(sys.argv[1])
for name1, name2, r, t in pairs:
    if only is not None and frozenset((name1, name2)) not in only: continue
    (r1, t1), (r2, t2) = gt[name1], gt[name2]
    rg = mul(r2, tr(r1)); tg = [t2[i] - sum(rg[i][k]*t1[k] for k in range(3)) for i in range(3)]
    d = mul(r, tr(rg)); c = (d[0][0]+d[1][1]+d[2][2]-1)/2
    rot.append(math.degrees(math.acos(max(-1, min(1, c)))))
    nt, ng = math.sqrt(sum(v*v for v in t)), math.sqrt(sum(v*v for v in tg))
    direction.append(math.degrees(math.acos(max(-1, min(1, sum(t[i]*tg[i] for i in range(3))/nt/ng)))))
rot.sort(); direction.sort()
pct = lambda v, p: v[min(len(v)-1, int(p*len(v)))]
print(f"{len(rot)} pairs with a pose: rotation error median {pct(rot,.5):.3f} deg, "
      f"90 % {pct(rot,.9):.3f}, max {rot[-1]:.3f}; direction median {pct(direction,.5):.3f} deg, "
      f"90 % {pct(direction,.9):.3f}")
