"""Video → trajectory: find the box's tags in every frame, fuse them into one box pose per frame,
smooth the clip, and express the motion relative to the box's starting pose.

Modules: :mod:`.camera` (intrinsics from the project's JSON, OpenCV or ROS calibration files),
:mod:`.layout` (where the tags are on the box), :mod:`.corners` (sub-pixel corners from the tag's
edges, code check), :mod:`.detect` (tracking every tag through a video), :mod:`.fuse` (one box
pose per frame from all tags), :mod:`.planar` (the table plane, planar motion), :mod:`.smooth`
(Kalman filter + RTS smoother), :mod:`.trajectory` (the whole chain and pose utilities),
:mod:`.extract` (video file → trajectory → what a demo stores), :mod:`.report` (preview video,
plot).

Conventions: metres, seconds, radians; quaternions ``(w, x, y, z)``; poses ``(N, 7)``
``[x, y, z, qw, qx, qy, qz]``; camera-frame poses ``(F, 4, 4)`` in OpenCV's camera frame.
"""

from robosuite_push.vision.camera import SUPPORTED_TAG_FAMILIES, CameraIntrinsics, load_camera
from robosuite_push.vision.detect import (
    OPENCV_TO_APRILTAG,
    MultiTagTracker,
    TagDetections,
    TagHit,
    TagTrack,
    TagTracker,
    detect_tag,
    detect_tags,
    file_sha256,
    make_detector,
    read_frames,
    tag_object_points,
    tag_pose_candidates,
    track_from_detections,
)
from robosuite_push.vision.layout import BoxLayout, load_layout
from robosuite_push.vision.trajectory import (
    MOTION_MODES,
    BoxTrajectory,
    check_coverage,
    estimate_table_normal,
    extract_box_trajectory,
    format_ranges,
    interpolate_gaps,
    invert_transforms,
    matrices_to_poses,
    missing_frame_ranges,
    planar_motion,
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
    "MultiTagTracker",
    "TagDetections",
    "TagHit",
    "TagTrack",
    "TagTracker",
    "detect_tag",
    "detect_tags",
    "file_sha256",
    "make_detector",
    "read_frames",
    "tag_object_points",
    "tag_pose_candidates",
    "track_from_detections",
    "BoxLayout",
    "load_layout",
    "MOTION_MODES",
    "BoxTrajectory",
    "check_coverage",
    "estimate_table_normal",
    "extract_box_trajectory",
    "format_ranges",
    "interpolate_gaps",
    "invert_transforms",
    "matrices_to_poses",
    "missing_frame_ranges",
    "planar_motion",
    "poses_to_matrices",
    "relative_box_motion",
    "resample",
    "tag_to_box_transform",
]
