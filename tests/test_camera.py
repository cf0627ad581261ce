"""The camera tracker on videos rendered from the millirobot simulator, whose stride is known."""

import threading
import time

import numpy as np
import pytest
from conftest import ROOT

from gaitctl.core.errors import RobotFault
from gaitctl.core.recipe import load_recipe
from gaitctl.core.trial import Execution, TrialContext
from gaitctl.rigs.trackers.camera import CameraTracker, render_video
from gaitctl.systems.millirobot.robot import Millirobot, MillirobotConfig

SPACE = load_recipe(ROOT / "recipes" / "millirobot_space.yaml").space


@pytest.mark.parametrize("params", [{"B_max": 10, "f": 11, "alpha1": 30, "alpha2": 60},
                                    {"B_max": 12, "f": 4, "alpha1": 15, "alpha2": 70}])
def test_the_camera_measures_the_stride_the_simulator_walked(tmp_path, params):
    robot = Millirobot(MillirobotConfig(record_trajectory=True), space=SPACE)
    robot.connect()
    execution = robot.execute(params, np.random.default_rng(4))
    track = execution.artifacts["com_mm"][:, 1]
    render_video(str(tmp_path / "trial-0.avi"), track)
    tracker = CameraTracker(CameraTracker.Config(video=str(tmp_path / "trial-{trial}.avi")), space=SPACE)
    tracker.connect()
    context = TrialContext(0, 1, 0, 1, params)
    tracker.begin(context)
    measurement = tracker.measure(execution, context, np.random.default_rng(0))
    assert measurement.score == pytest.approx(execution.truth, abs=0.0027)  # one pixel over ten steps
    assert measurement.observations["frames_tracked"] == len(track)
    centroids = measurement.raw["camera_centroid"].values  # every tracked frame, time first
    assert len(centroids) == len(track) and centroids[0, 0] == 0.0
    assert (centroids[-1, 1] - centroids[0, 1]) * 27.0 / 1000 == pytest.approx(track[-1] - track[0], abs=0.03)


def test_a_missing_video_and_an_empty_one_are_faults(tmp_path):
    tracker = CameraTracker(CameraTracker.Config(video=str(tmp_path / "nope-{trial}.avi")), space=SPACE)
    tracker.connect()
    with pytest.raises(RobotFault, match="cannot be opened"):
        tracker.begin(TrialContext(0, 1, 0, 1, {}))
    import cv2
    writer = cv2.VideoWriter(str(tmp_path / "blank-0.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 60, (320, 160))
    for _ in range(5):  # an empty floor: the robot is not in view
        writer.write(np.full((160, 320, 3), 220, dtype=np.uint8))
    writer.release()
    blank = CameraTracker(CameraTracker.Config(video=str(tmp_path / "blank-{trial}.avi")), space=SPACE)
    blank.connect()
    blank.begin(TrialContext(0, 1, 0, 1, {}))
    with pytest.raises(RobotFault, match="seen in 0 frames"):
        blank.measure(None, TrialContext(0, 1, 0, 1, {}), np.random.default_rng(0))


def test_a_dead_camera_cannot_hang_the_run(tmp_path):
    tracker = CameraTracker(CameraTracker.Config(video=str(tmp_path / "x-{trial}.avi"), frame_timeout_s=0.3),
                            space=SPACE)
    tracker.connect()

    class Frozen:  # a camera that opened, then never delivers another frame
        def read(self):
            threading.Event().wait(60)
            return False, None

        def release(self):
            return None

    from gaitctl.rigs.trackers import camera
    tracker._capture = Frozen()
    tracker._grabber = camera._Grabber(tracker._capture)
    tracker._grabber.start()
    began = time.monotonic()
    with pytest.raises(RobotFault, match="no frame in 0.3 s"):
        tracker.measure(None, TrialContext(0, 1, 0, 1, {}), np.random.default_rng(0))
    assert time.monotonic() - began < 1.0


def test_a_live_camera_measures_the_execution_however_fast_frames_keep_coming(monkeypatch):
    """A 30 fps camera never stops delivering: measure takes the frames of the execution and
    returns, instead of waiting for a gap that never comes."""
    import cv2

    frame = np.full((160, 320, 3), 220, dtype=np.uint8)
    frame[60:100, 100:140] = 30  # the robot, standing still

    class Live:
        def __init__(self, index):
            self.next = time.monotonic()

        def isOpened(self):  # noqa: N802 - OpenCV's name
            return True

        def read(self):
            self.next += 1 / 30
            time.sleep(max(0.0, self.next - time.monotonic()))
            return True, frame

        def release(self):
            return None

    monkeypatch.setattr(cv2, "VideoCapture", Live)
    tracker = CameraTracker(CameraTracker.Config(device=0, frame_timeout_s=2.0, steps=1), space=SPACE)
    tracker.connect()
    context = TrialContext(0, 1, 0, 1, {})
    tracker.begin(context)
    time.sleep(0.5)  # the robot executes
    result = []
    measuring = threading.Thread(target=lambda: result.append(tracker.measure(Execution(), context,
                                                                               np.random.default_rng(0))), daemon=True)
    measuring.start()
    measuring.join(timeout=10)  # its deadline is 2 s after the call
    assert not measuring.is_alive(), "measure() did not return while frames kept coming"
    (measurement,) = result
    assert measurement.score == 0.0 and 2 <= measurement.observations["frames_tracked"] <= 0.5 * 30 + 2 * 30


def test_exactly_one_source():
    with pytest.raises(ValueError, match="exactly one of device"):
        CameraTracker.Config(device=0, video="a.avi")
