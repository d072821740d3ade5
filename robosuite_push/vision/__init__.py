"""Video → trajectory: tag detection, box motion relative to the first frame, resampling.

Conventions: metres, seconds, radians; quaternions ``(w, x, y, z)``; poses ``(N, 7)``
``[x, y, z, qw, qx, qy, qz]``; camera-frame detections ``(F, 4, 4)``.
"""

from robosuite_push.vision.camera import SUPPORTED_TAG_FAMILIES, CameraIntrinsics, load_camera
from robosuite_push.vision.detect import (
    OPENCV_TO_APRILTAG,
    TagTrack,
    TagTracker,
    detect_tag,
    file_sha256,
    make_detector,
    tag_object_points,
)
from robosuite_push.vision.trajectory import (
    estimate_table_normal,
    format_ranges,
    interpolate_gaps,
    invert_transforms,
    matrices_to_poses,
    missing_frame_ranges,
    poses_to_matrices,
    relative_box_motion,
    resample,
    tag_to_box_transform,
)

__all__ = [
    "SUPPORTED_TAG_FAMILIES",
    "CameraIntrinsics",
    "load_camera",
    "OPENCV_TO_APRILTAG",
    "TagTrack",
    "TagTracker",
    "detect_tag",
    "file_sha256",
    "make_detector",
    "tag_object_points",
    "estimate_table_normal",
    "format_ranges",
    "interpolate_gaps",
    "invert_transforms",
    "matrices_to_poses",
    "missing_frame_ranges",
    "poses_to_matrices",
    "relative_box_motion",
    "resample",
    "tag_to_box_transform",
]
