"""Shear frames with a device for the device tests: a job on matrix files with a small HMD,
seeded records, and scipy's lsim of the frame (with a tuned mass as one more storey) as the
independent expectation."""


from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FRAME3 = (128.8, 13.52, 33908.0)  # §2.6.3: kg, N s/m, N/m per storey
HMD_KG = 2.0


def frame_matrices(m, c, k, n):
    M = m * np.eye(n)
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k
        if i + 1 < n:
            K[i, i] += k
            K[i, i + 1] = K[i + 1, i] = -k
    return M, (c / k) * K, K


def frame_job(tmp_path, ground, storeys=3, frame=FRAME3):
    """A shear frame of identical storeys (matrix files), a small HMD on the top floor, and
    ``ground`` (m/s^2 at 100 Hz) as the job's record, unscaled."""
    M, C, K = frame_matrices(*frame, storeys)
    for name, a in (("M", M), ("C", C), ("K", K)):
        np.savetxt(tmp_path / f"{name}.txt", a)
    np.savetxt(tmp_path / "ground.txt", ground)
    job = tmp_path / "frame.toml"
    job.write_text(f"""name = "frame"
[model]
mass = "M.txt"
stiffness = "K.txt"
damping = "C.txt"
[exciter]
type = "hmd"
floor = {storeys}
mass_kg = {HMD_KG}
[load]
type = "ground"
file = "ground.txt"
unit = "m/s^2"
dt_s = 0.01
[design]
targets = ["{storeys}:acceleration"]
""")
    return str(job), (M, C, K)


def quake(seconds=10.0, peak=1.0, seed=5):
    """A seeded broadband record (m/s^2 at 100 Hz) with ramps, scaled to ``peak``."""
    rng = np.random.default_rng(seed)
    n = int(seconds * 100)
    a = np.convolve(rng.standard_normal(n), np.hanning(15), "same")
    t = np.arange(n) / 100.0
    a *= np.clip(np.minimum(t, t[-1] - t) / 1.0, 0, 1)
    return peak * a / np.max(np.abs(a))


def lsim(M, C, K, pattern, u):
    """Independent expectation: scipy's lsim of M x'' + C x' + K x = pattern u (first-order
    hold), the absolute accelerations x'' + base, base = u for a ground motion (pattern
    -M 1) and 0 for a force."""
    import scipy.signal as ss

    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.concatenate([np.zeros(n), Mi @ pattern])[:, None]
    Cy = np.vstack([np.hstack([np.eye(n), np.zeros((n, n))]), np.hstack([-Mi @ K, -Mi @ C])])
    Dy = np.concatenate([np.zeros(n), Mi @ pattern])[:, None]
    t = np.arange(u.size) / 100.0
    _, y, _ = ss.lsim(ss.StateSpace(A, B, Cy, Dy), u, t)
    return y[:, :n].T, y[:, n:].T


def with_tmd(M, C, K, m, k, c):
    """The frame with a tuned mass (m, k, c) above its top floor: one more shear storey."""
    n = M.shape[0]
    Ma, Ca, Ka = (np.pad(a, [(0, 1), (0, 1)]) for a in (M, C, K))
    Ma[n, n] = m
    for mat, v in ((Ka, k), (Ca, c)):
        mat[n - 1, n - 1] += v
        mat[n, n] += v
        mat[n - 1, n] = mat[n, n - 1] = -v
    return Ma, Ca, Ka


def response_columns(out):
    header = (out / "response.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(out / "response.csv", delimiter=",", skiprows=1)
    return {h: data[:, i] for i, h in enumerate(header)}


def nrms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))
