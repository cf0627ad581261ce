"""A camera tracker (OpenCV): segments the robot's dark silhouette in each frame, follows its
centroid, converts pixels to mm and reports the stride, the mean displacement per step.

The source is a live device (`device: 0`) or recorded videos (`video: "clips/trial-{trial}.avi"`,
one per trial). Frames are grabbed by a worker thread, each stamped with its time. A live
camera measures the execution: the frames from `begin` until `measure` is called (the robot
has finished), taken within `frame_timeout_s` of that moment, however fast frames keep coming.
A video is read to its end. A camera that delivers no frame within `frame_timeout_s` is a
RobotFault, so a dead camera cannot hang the run. `render_video` draws a simulator's COM track as such a video, for testing the
tracker on a known stride.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gaitctl.core.errors import GaitctlError, RobotFault, RobotLost
from gaitctl.core.extras import Extra
from gaitctl.core.tracker import Tracker
from gaitctl.core.trial import Execution, Measurement, Series, TrialContext


OPENCV = Extra("camera", ("cv2",), "OpenCV")


class CameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    device: int | None = Field(None, ge=0, description="live camera index")
    video: str | None = Field(None, description="recorded video per trial; {trial} and {repeat} are filled in")
    pixel_um: float = Field(27.0, gt=0, description="size of one pixel at the robot")
    steps: int = Field(10, ge=1, description="steps in one execution (stride = displacement / steps), "
                                              "unless the robot reports how many it made")
    threshold: int = Field(100, ge=1, le=254, description="grey level below which a pixel is the robot")
    min_area_px: int = Field(20, ge=1, description="smaller blobs are noise")
    frame_timeout_s: float = Field(2.0, gt=0)

    @model_validator(mode="after")
    def _one_source(self) -> CameraConfig:
        if (self.device is None) == (self.video is None):
            raise ValueError("give exactly one of device (a live camera) or video (recordings)")
        return self


def centroid(frame: np.ndarray, threshold: int, min_area: int) -> tuple[float, float] | None:
    """Centroid (x, y) in pixels of the largest dark blob, or None when there is none."""
    import cv2

    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
    _, mask = cv2.threshold(grey, threshold, 255, cv2.THRESH_BINARY_INV)
    count, _, stats, centres = cv2.connectedComponentsWithStats(mask)
    if count < 2:
        return None
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[largest, cv2.CC_STAT_AREA] < min_area:
        return None
    return float(centres[largest][0]), float(centres[largest][1])


class _Grabber(threading.Thread):
    """Reads (time, frame) pairs into a queue until stopped or the source ends, then None."""

    def __init__(self, capture):
        super().__init__(daemon=True)
        self.capture = capture
        self.frames: queue.Queue = queue.Queue()
        self.stopping = threading.Event()

    def run(self) -> None:
        while not self.stopping.is_set():
            ok, frame = self.capture.read()
            if not ok:
                break
            self.frames.put((time.monotonic(), frame))
        self.frames.put(None)


class CameraTracker(Tracker):
    Config = CameraConfig

    @classmethod
    def needs(cls, config: CameraConfig) -> tuple[Extra, ...]:
        return (OPENCV,)

    @classmethod
    def score_unit(cls, config: CameraConfig) -> str:
        return "mm per step"

    def connect(self) -> None:
        import cv2

        self._cv2 = cv2
        if self.config.device is not None:  # a missing camera stops the run before its first trial
            capture = cv2.VideoCapture(self.config.device)
            opened = capture.isOpened()
            capture.release()
            if not opened:
                raise GaitctlError(f"camera {self.config.device} cannot be opened")

    def begin(self, context: TrialContext) -> None:
        c = self.config
        source = c.device if c.device is not None else c.video.format(trial=context.trial, repeat=context.repeat)
        capture = self._cv2.VideoCapture(source)
        if not capture.isOpened():
            raise RobotFault(f"the camera source {source!r} cannot be opened")
        self._capture = capture
        self._grabber = _Grabber(capture)
        self._grabber.start()

    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        c = self.config
        live = c.device is not None
        ended = time.monotonic()
        if live:
            self._grabber.stopping.set()  # the execution is over: no frame after it counts
        points, times = [], []
        deadline = ended + c.frame_timeout_s  # for a live camera, the whole measurement's
        try:
            while True:
                try:
                    item = self._grabber.frames.get(timeout=max(0.0, deadline - time.monotonic()))
                except queue.Empty:
                    if live and points:
                        break  # the grabber is stuck in a read: keep what was seen
                    raise RobotFault(f"the camera delivered no frame in {c.frame_timeout_s:g} s") from None
                if item is None or (live and item[0] > ended):
                    break
                if not live:
                    deadline = time.monotonic() + c.frame_timeout_s
                found = centroid(item[1], c.threshold, c.min_area_px)
                if found is not None:
                    points.append(found)
                    times.append(item[0])
        finally:
            self._grabber.stopping.set()
            self._capture.release()
        if len(points) < 2:
            raise RobotLost(f"the camera lost the robot: seen in {len(points)} frames, at least 2 needed")
        dx_px = points[-1][0] - points[0][0]
        stride_mm = dx_px * c.pixel_um / 1000.0 / int(execution.observations.get("steps", c.steps))
        track = Series(("t_s", "x_px", "y_px"), np.column_stack([np.subtract(times, times[0]), points]))
        return Measurement(stride_mm, {**execution.observations, "frames_tracked": len(points),
                                       "track_px": [round(p[0], 2) for p in points[:: max(1, len(points) // 50)]]},
                           execution.artifacts, raw={"camera_centroid": track})


def render_video(path: str, track_mm: np.ndarray, pixel_um: float = 27.0, fps: float = 60.0,
                 body_mm: float = 3.7) -> None:
    """Draw a dark robot silhouette at each COM position (mm, along x) on a light floor."""
    import cv2

    scale = 1000.0 / pixel_um
    half_length, half_height = body_mm * scale / 2, 0.185 * scale * 2
    origin = 40 + half_length
    width = int(2 * origin + (float(np.max(track_mm)) - min(0.0, float(np.min(track_mm)))) * scale) // 16 * 16 + 16
    size = (width, 160)
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    if not writer.isOpened():
        raise GaitctlError(f"cannot write video {path}")
    for x_mm in track_mm:
        frame = np.full((size[1], size[0], 3), 220, dtype=np.uint8)
        centre = origin + x_mm * scale
        top_left = (int(round(centre - half_length)), size[1] // 2 - int(half_height))
        bottom_right = (int(round(centre + half_length)), size[1] // 2 + int(half_height))
        cv2.rectangle(frame, top_left, bottom_right, (30, 30, 30), thickness=-1)
        writer.write(frame)
    writer.release()
