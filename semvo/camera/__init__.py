"""Camera models (OCamCalib, pinhole, Kannala-Brandt fisheye), calibration files and the annular <->
panorama mapping."""

from semvo.camera.base import Camera, Mount, angle_from_axis_deg
from semvo.camera.calib_io import camera_from_dict, camera_from_kalibr, load_calibration, save_calibration
from semvo.camera.kannala_brandt import KannalaBrandtCamera
from semvo.camera.ocam import OCamCamera
from semvo.camera.panorama import Panorama
from semvo.camera.pinhole import PinholeCamera

__all__ = [
    "Camera", "KannalaBrandtCamera", "Mount", "OCamCamera", "Panorama", "PinholeCamera",
    "angle_from_axis_deg",
    "camera_from_dict", "camera_from_kalibr", "load_calibration", "save_calibration",
]
