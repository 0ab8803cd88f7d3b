"""Writes tiny EuRoC / TUM-VI folders for tests (importable: pytest puts tests/ on the path)."""

import cv2
from bag_factory import frame_image
from scipy.spatial.transform import Rotation

from semvo.io.stamps import pose_matrix

T0_NS = 1_403_636_579_763_555_584  # EuRoC MH_01's first frame
STEP_NS = 50_000_000  # 20 Hz
FRAMES = 4
# the camera 5 cm to the body's right, turned 90 deg about z
T_BODY_CAM = pose_matrix((0.05, 0, 0), Rotation.from_euler("z", 90, degrees=True).as_quat())


def _sensor_yaml(distortion: str = "radial-tangential") -> str:
    T_BS = ", ".join(f"{float(v)!r}" for v in T_BODY_CAM.ravel())
    return ("%YAML:1.0\nsensor_type: camera\ncomment: VI-Sensor cam0\n"
            f"T_BS:\n  cols: 4\n  rows: 4\n  data: [{T_BS}]\nrate_hz: 20\nresolution: [96, 72]\n"
            "camera_model: pinhole\nintrinsics: [60.0, 61.0, 47.5, 35.5]\n"
            f"distortion_model: {distortion}\ndistortion_coefficients: [-0.28, 0.07, 0.0002, 0.00002]\n")


def make_euroc(root, stamps_ns=None, distortion="radial-tangential", groundtruth=True):
    """root/mav0 with cam0 (frames at 20 Hz) and ground truth at 200 Hz: the body moves along x at
    1 m/s and turns about z at 10 deg/s."""
    stamps_ns = [T0_NS + i * STEP_NS for i in range(FRAMES)] if stamps_ns is None else stamps_ns
    cam = root / "mav0" / "cam0"
    (cam / "data").mkdir(parents=True)
    lines = ["#timestamp [ns],filename"]
    for i, stamp_ns in enumerate(stamps_ns):
        cv2.imwrite(str(cam / "data" / f"{stamp_ns}.png"), frame_image(i)[:, :, 0])
        lines.append(f"{stamp_ns},{stamp_ns}.png")
    (cam / "data.csv").write_text("\n".join(lines) + "\n")
    (cam / "sensor.yaml").write_text(_sensor_yaml(distortion))
    if groundtruth:
        gt = root / "mav0" / "state_groundtruth_estimate0"
        gt.mkdir()
        rows = ["#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
                "q_RS_z [], v_RS_R_x [m s^-1], ..."]
        for k in range(-2, 10 * FRAMES):
            t_ns = T0_NS + k * STEP_NS // 10
            seconds = (t_ns - T0_NS) / 1e9
            x, y, z, w = map(float, Rotation.from_euler("z", 10 * seconds, degrees=True).as_quat())
            rows.append(f"{t_ns},{seconds!r},0.0,1.0,{w!r},{x!r},{y!r},{z!r},0,0,0,0,0,0,0,0,0")
        (gt / "data.csv").write_text("\n".join(rows) + "\n")
    return root
