"""A ten-storey 3-D steel moment frame for OpenSeesPy: 3 x 3 bays of 6 m, storeys of 3.5 m,
columns and beams in two elements each, a rigid diaphragm per floor with its master node at the
centre (node 10000 + floor), floor mass 400 t lumped on the column nodes."""

import openseespy.opensees as ops

BAY, STOREY, N_FLOORS, LINES = 6.0, 3.5, 10, 4
E, G = 200e9, 77e9
COL = (0.045, 1.5e-4, 2.5e-3, 2.5e-3)   # A, J, Iy, Iz (m^2, m^4)
BEAM = (0.015, 2e-5, 1.5e-4, 1.2e-3)
FLOOR_MASS = 400e3

ops.wipe()
ops.model("basic", "-ndm", 3, "-ndf", 6)
ops.geomTransf("Linear", 1, 1.0, 0.0, 0.0)   # columns (local x along z)
ops.geomTransf("Linear", 2, 0.0, 0.0, 1.0)   # beams


def tag(level, i, j):
    return 100 * level + 10 * i + j + 1


for i in range(LINES):
    for j in range(LINES):
        ops.node(tag(0, i, j), i * BAY, j * BAY, 0.0)
        ops.fix(tag(0, i, j), 1, 1, 1, 1, 1, 1)
ele = [0]
node_id = [50000]


def member(a, b, section, transf):
    """Two elastic beam-column elements from node a to b through a new mid node."""
    ca, cb = ops.nodeCoord(a), ops.nodeCoord(b)
    node_id[0] += 1
    mid = node_id[0]
    ops.node(mid, *[(x + y) / 2 for x, y in zip(ca, cb, strict=True)])
    A, J, Iy, Iz = section
    for n1, n2 in ((a, mid), (mid, b)):
        ele[0] += 1
        ops.element("elasticBeamColumn", ele[0], n1, n2, A, E, G, J, Iy, Iz, transf)
    return mid


node_mass = FLOOR_MASS / LINES**2
for level in range(1, N_FLOORS + 1):
    z = level * STOREY
    for i in range(LINES):
        for j in range(LINES):
            ops.node(tag(level, i, j), i * BAY, j * BAY, z)
            ops.mass(tag(level, i, j), node_mass, node_mass, node_mass, 0.0, 0.0, 0.0)
            member(tag(level - 1, i, j), tag(level, i, j), COL, 1)
    slaves = [tag(level, i, j) for i in range(LINES) for j in range(LINES)]
    for i in range(LINES):
        for j in range(LINES):
            if i + 1 < LINES:
                slaves.append(member(tag(level, i, j), tag(level, i + 1, j), BEAM, 2))
            if j + 1 < LINES:
                slaves.append(member(tag(level, i, j), tag(level, i, j + 1), BEAM, 2))
    master = 10000 + level
    c = BAY * (LINES - 1) / 2
    ops.node(master, c, c, z)
    ops.fix(master, 0, 0, 1, 1, 1, 0)
    ops.rigidDiaphragm(3, master, *slaves)
