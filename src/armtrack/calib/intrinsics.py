"""Camera intrinsics and distortion from checkerboard views (OpenCV's ``calibrateCamera``).

The model is OpenCV's pinhole with radial-tangential distortion k1, k2, p1, p2, k3, the one
:class:`~armtrack.geometry.camera.Camera` uses.
"""

from __future__ import annotations

import glob
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from armtrack.calib.checkerboard import Board, find_corners, to_gray
from armtrack.errors import UserError
from armtrack.geometry.camera import Camera

FloatArray = NDArray[np.float64]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")

#: Fewest views calibrateCamera is given; fewer cannot pin focal length, centre and distortion.
MIN_VIEWS = 3


@dataclass(frozen=True)
class View:
    """Checkerboard corners found in one image."""

    name: str
    uv_px: FloatArray  # (N, 2) corners, OpenCV's order


@dataclass(frozen=True, eq=False)
class IntrinsicsResult:
    """The outcome of :func:`calibrate_intrinsics`.

    Attributes
    ----------
    camera : Camera
        The calibrated intrinsics and distortion (5 values); identity pose at the origin.
    rms_px : float
        RMS reprojection error over all corners of all views, pixels.
    per_view_rms_px : (V,) array
        RMS reprojection error of each view, pixels.
    views : tuple of View
        The views used, in the order of ``per_view_rms_px``.
    std_intrinsics : (5,) array
        Standard deviations of fx, fy, cx, cy (pixels) and k1, as OpenCV estimates them.
    coverage : float
        Fraction of the cells of an 8 x 6 grid over the image that hold a corner of some view.
    """

    camera: Camera
    rms_px: float
    per_view_rms_px: FloatArray
    views: tuple[View, ...]
    std_intrinsics: FloatArray
    coverage: float


# ---------------------------------------------------------------------- image sources
def list_images(spec: str) -> list[Path]:
    """Image files named by a folder (its images, sorted by name) or a glob pattern.

    Raises
    ------
    UserError
        If nothing matches.
    """
    path = Path(spec)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            kinds = ", ".join(IMAGE_SUFFIXES[:3])
            raise UserError(f"--images: no image files ({kinds}, ...) in folder {spec}")
        return files
    matches = sorted(Path(p) for p in glob.glob(spec) if Path(p).suffix.lower() in IMAGE_SUFFIXES)
    if not matches:
        if not any(ch in spec for ch in "*?["):
            raise UserError(f"--images: {spec} is neither a folder nor an existing image file")
        raise UserError(f"--images: no image files match {spec}")
    return matches


def iter_image_frames(files: Sequence[Path], *, every: int = 1) -> Iterator[tuple[str, NDArray[np.uint8]]]:
    """Yield ``(name, grey image)`` for every ``every``-th file."""
    for path in list(files)[::every]:
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise UserError(f"{path}: not an image OpenCV can read")
        yield path.name, to_gray(img)


def iter_video_frames(path: str | Path, *, every: int = 1) -> Iterator[tuple[str, NDArray[np.uint8]]]:
    """Yield ``(name, grey image)`` for every ``every``-th frame of a video file."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"--video: {path} not found")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise UserError(f"--video: {path} is not a video OpenCV can read")
        index = 0
        while True:
            if index % every == 0:
                ok, frame = cap.read()
                if not ok:
                    break
                yield f"frame {index}", to_gray(frame)
            elif not cap.grab():
                break
            index += 1
    finally:
        cap.release()


def video_fps(path: str | Path) -> float | None:
    """The frame rate a video file declares, or None."""
    cap = cv2.VideoCapture(str(path))
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS)) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return fps if np.isfinite(fps) and fps > 0 else None


def detect_views(
    frames: Iterator[tuple[str, NDArray[np.uint8]]], board: Board
) -> tuple[list[View], int, tuple[int, int] | None]:
    """Find the board in each frame.

    Returns
    -------
    views : list of View
        The frames where the whole board was found.
    n_frames : int
        How many frames were looked at.
    image_size : (width, height) or None
        The size shared by all frames (None if there were none).

    Raises
    ------
    UserError
        If the frames do not all have the same size.
    """
    views: list[View] = []
    size: tuple[int, int] | None = None
    n = 0
    for name, gray in frames:
        n += 1
        this = (int(gray.shape[1]), int(gray.shape[0]))
        if size is None:
            size = this
        elif this != size:
            raise UserError(
                f"{name}: image size {this[0]}x{this[1]} differs from the first image's, {size[0]}x{size[1]}"
            )
        uv = find_corners(gray, board)
        if uv is not None:
            views.append(View(name, uv))
    return views, n, size


def select_views(views: Sequence[View], max_views: int) -> list[View]:
    """At most ``max_views`` views, evenly spread over the sequence."""
    if len(views) <= max_views:
        return list(views)
    keep = np.unique(np.linspace(0, len(views) - 1, max_views).round().astype(int))
    return [views[i] for i in keep]


# ---------------------------------------------------------------------- calibration
def _coverage(views: Sequence[View], width: int, height: int, cells: tuple[int, int] = (8, 6)) -> float:
    uv = np.concatenate([v.uv_px for v in views])
    cx = np.clip((uv[:, 0] / width * cells[0]).astype(int), 0, cells[0] - 1)
    cy = np.clip((uv[:, 1] / height * cells[1]).astype(int), 0, cells[1] - 1)
    return float(len(np.unique(cy * cells[0] + cx)) / (cells[0] * cells[1]))


def calibrate_intrinsics(
    views: Sequence[View],
    board: Board,
    image_size: tuple[int, int],
    *,
    fix_k3: bool = False,
    fix_tangential: bool = False,
) -> IntrinsicsResult:
    """Calibrate focal lengths, principal point and distortion from checkerboard views.

    Parameters
    ----------
    views : sequence of View
        At least :data:`MIN_VIEWS` views of ``board``.
    image_size : (width, height)
        Pixels.
    fix_k3, fix_tangential : bool
        Hold k3 (or p1, p2) at zero: steadier with few views or a narrow lens.

    Raises
    ------
    UserError
        With fewer than :data:`MIN_VIEWS` views, or if OpenCV fails.
    """
    if len(views) < MIN_VIEWS:
        raise UserError(f"calibration needs the board in at least {MIN_VIEWS} views, got {len(views)}")
    width, height = image_size
    obj = board.pts_board.astype(np.float32)
    object_points = [obj for _ in views]
    image_points = [v.uv_px.astype(np.float32).reshape(-1, 1, 2) for v in views]
    flags = 0
    if fix_k3:
        flags |= cv2.CALIB_FIX_K3
    if fix_tangential:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    try:
        rms, k, dist, rvecs, tvecs, std_in, _std_ex, per_view = cv2.calibrateCameraExtended(
            object_points,
            image_points,
            (width, height),
            np.eye(3),  # initial guesses, unused without CALIB_USE_INTRINSIC_GUESS
            np.zeros(5),
            flags=flags,
            criteria=criteria,
        )
    except cv2.error as exc:
        raise UserError(f"OpenCV calibration failed: {exc.msg.strip()}") from None
    dist5 = np.zeros(5)
    d = np.asarray(dist, dtype=float).ravel()[:5]
    dist5[: d.size] = d
    camera = Camera(
        width=int(width),
        height=int(height),
        fx=float(k[0, 0]),
        fy=float(k[1, 1]),
        cx=float(k[0, 2]),
        cy=float(k[1, 2]),
        distortion=dist5,
    )
    std = np.asarray(std_in, dtype=float).ravel()
    std5 = np.full(5, np.nan)
    std5[: min(5, std.size)] = std[:5]
    return IntrinsicsResult(
        camera=camera,
        rms_px=float(rms),
        per_view_rms_px=np.asarray(per_view, dtype=float).ravel(),
        views=tuple(views),
        std_intrinsics=std5,
        coverage=_coverage(views, width, height),
    )


def write_opencv_yaml(camera: Camera, path: str | Path, *, rms_px: float | None = None) -> None:
    """Write intrinsics as an OpenCV FileStorage YAML file.

    Keys: ``image_width``, ``image_height``, ``camera_matrix`` (3x3), ``distortion_coefficients``
    (1x5: k1, k2, p1, p2, k3) and, if given, ``avg_reprojection_error`` (pixels). This is the
    form ``intrinsics = "file.yaml"`` in a setup's ``[camera]`` reads.
    """
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    try:
        fs.write("image_width", int(camera.width))
        fs.write("image_height", int(camera.height))
        fs.write("camera_matrix", camera.matrix)
        dist = camera.distortion if np.any(camera.distortion[5:]) else camera.distortion[:5]
        fs.write("distortion_coefficients", np.asarray(dist, dtype=float).reshape(1, -1))
        if rms_px is not None:
            fs.write("avg_reprojection_error", float(rms_px))
    finally:
        fs.release()
