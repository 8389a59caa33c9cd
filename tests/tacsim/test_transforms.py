import numpy as np
from scipy.spatial.transform import Rotation

from tacsim.transforms import Pose


def test_pose_algebra_matches_homogeneous_matrices():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = Pose.from_rotation(rng.normal(size=3), Rotation.random(random_state=int(rng.integers(1e9))))
        b = Pose.from_rotation(rng.normal(size=3), Rotation.random(random_state=int(rng.integers(1e9))))
        assert np.allclose((a * b).matrix, a.matrix @ b.matrix)
        assert np.allclose((a * a.inv()).matrix, np.eye(4))
        pts = rng.normal(size=(5, 3))
        assert np.allclose(a.apply(pts), pts @ a.matrix[:3, :3].T + a.p)
        assert np.allclose(a.apply(pts[0]), a.matrix[:3, :3] @ pts[0] + a.p)
        assert np.allclose(a.matrix[:3, :3], a.rotation.as_matrix())
        assert np.allclose(Pose.from_xyzw(a.p, a.q_xyzw).q, a.q)
