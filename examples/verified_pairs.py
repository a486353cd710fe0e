#!/usr/bin/env python3
"""Which of the pairs that a reference database verifies (colmap's SIFT: feature_extractor +
exhaustive_matcher) another database verifies too (varcal match's), by image names, and by the
reference pair's in-plane turn and scale change: a similarity fitted by least squares to the
reference inliers (keypoints x2 = s R x1 + t). A pair counts as verified when its
two_view_geometries row has inliers. Standard library only.

Usage: verified_pairs.py REFERENCE_DATABASE DATABASE [MIN_REFERENCE_INLIERS (default 25)]
"""
import cmath, math, sqlite3, struct, sys

PAIR_ID_FACTOR = 2147483647


def verified(path):
    db = sqlite3.connect(path)
    names = dict(db.execute('SELECT image_id, name FROM images'))
    pairs = {}
    for pair_id, rows, data in db.execute(
            'SELECT pair_id, rows, data FROM two_view_geometries WHERE rows > 0'):
        id1, id2 = pair_id // PAIR_ID_FACTOR, pair_id % PAIR_ID_FACTOR
        pairs[(names[id1], names[id2])] = (id1, id2, struct.unpack('%dI' % (2 * rows), data))
    return db, pairs


def keypoints(db, image_id):
    rows, cols, data = db.execute(
        'SELECT rows, cols, data FROM keypoints WHERE image_id = ?', (image_id,)).fetchone()
    values = struct.unpack('%df' % (rows * cols), data)
    return [complex(values[k * cols], values[k * cols + 1]) for k in range(rows)]


def similarity(db, id1, id2, matches):
    """Turn (degrees) and scale of the least-squares similarity of the matched keypoints."""
    points1, points2 = keypoints(db, id1), keypoints(db, id2)
    z1 = [points1[matches[2 * k]] for k in range(len(matches) // 2)]
    z2 = [points2[matches[2 * k + 1]] for k in range(len(matches) // 2)]
    m1, m2 = sum(z1) / len(z1), sum(z2) / len(z2)
    a = sum((b - m2) * (x - m1).conjugate() for x, b in zip(z1, z2)) / sum(
        abs(x - m1) ** 2 for x in z1)
    return abs(math.degrees(cmath.phase(a))), max(abs(a), 1 / abs(a))


reference_db, reference = verified(sys.argv[1])
_, other = verified(sys.argv[2])
min_inliers = int(sys.argv[3]) if len(sys.argv) > 3 else 25
found = {tuple(sorted(p)) for p in other}
rows = []
for names, (id1, id2, matches) in reference.items():
    if len(matches) // 2 < min_inliers:
        continue
    turn, scale = similarity(reference_db, id1, id2, matches)
    rows.append((turn, scale, len(matches) // 2, tuple(sorted(names)) in found))
reference_names = {tuple(sorted(p)) for p in reference}
print('reference pairs with >= %d inliers: %d, verified in %s: %d (%.1f %%); of all %d reference '
      'pairs: %d; pairs the reference does not verify: %d' % (
          min_inliers, len(rows), sys.argv[2], sum(r[3] for r in rows),
          100.0 * sum(r[3] for r in rows) / max(1, len(rows)), len(reference_names),
          len(found & reference_names), len(found - reference_names)))


def table(title, key, edges):
    print(title)
    for lo, hi in zip(edges[:-1], edges[1:]):
        selected = [r for r in rows if lo <= key(r) < hi]
        if selected:
            print('  [%g, %g): %d of %d' % (lo, hi, sum(r[3] for r in selected), len(selected)))


table('by turn (degrees), pairs with a scale change under 1.3:',
      lambda r: r[0] if r[1] < 1.3 else float('inf'), [0, 5, 10, 20, 45, 90, 180.01])
table('by scale change, pairs turned by less than 10 degrees:',
      lambda r: r[1] if r[0] < 10 else float('inf'), [1, 1.1, 1.3, 1.5, 2, 1e9])
table('by reference inliers:', lambda r: r[2], [0, 100, 300, 1000, 1e9])
