"""posewatch — online monitoring of neural 3D human pose-and-shape estimators (Gupta & Carlone, ITSC 2020).

A thin Python layer over the C++ library (the Open3D split): every object is the C++ one, numpy arrays go in and
out (torch tensors through ``.numpy()``), the GIL is released while posewatch works, and C++ ``Status`` errors
arrive as :class:`NotFoundError` (a ``FileNotFoundError``), :class:`InvalidArgumentError` (a ``ValueError``) or
:class:`StatusError` (a ``RuntimeError``) with the messages the CLI prints.

Online, inside an evaluation loop::

    import posewatch
    suite = posewatch.MonitorSuite(monitors=["feature", "canny", "time"], reject={"canny": 0.8})
    state = posewatch.StreamState()                       # one per camera stream
    for images, centers, scales in loader:
        pred_vertices, _, pred_camera, _, pred_betas = model(images)      # GraphCMR
        for i in range(len(images)):
            v = suite.evaluate(bgr[i], centers[i], scales[i], pred_vertices[i].numpy(),
                               pred_camera[i].numpy(), pred_betas[i].numpy(), person_id, state)
            if v.rejected: ...

Offline, the CLI's tables::

    ds = posewatch.Dataset.open("out/demo/studio")
    losses = ds.losses()                                  # posewatch losses
    scores = posewatch.score(ds, monitors=["feature", "canny", "time"])   # posewatch score
    res = posewatch.evaluate(ds, scores, out="report/")   # posewatch evaluate: Tables I-III
"""

from ._posewatch import (  # noqa: F401
    WITH_LEARN,
    BodyModel,
    Dataset,
    Error,
    FrameVerdict,
    InvalidArgumentError,
    MonitorOutput,
    MonitorSuite,
    NotFoundError,
    RejectRules,
    ScoreTable,
    StatusError,
    StreamState,
    __version__,
    crop_image,
    evaluate,
    evaluate_defaults,
    losses,
    num_threads,
    render_silhouette,
    score,
    set_log_level,
    set_log_sink,
    set_threads,
)

if WITH_LEARN:  # LibTorch builds: the learned estimator
    from ._posewatch import HmrEstimator  # noqa: F401

__all__ = [
    "BodyModel", "Dataset", "Error", "FrameVerdict", "InvalidArgumentError", "MonitorOutput", "MonitorSuite",
    "NotFoundError", "RejectRules", "ScoreTable", "StatusError", "StreamState", "crop_image", "evaluate",
    "evaluate_defaults", "losses",
    "log_to_python_logging", "num_threads", "render_silhouette", "score", "set_log_level", "set_log_sink",
    "set_threads",
] + (["HmrEstimator"] if WITH_LEARN else [])


def log_to_python_logging(logger_name="posewatch"):
    """Routes posewatch's log messages to the standard ``logging`` module (logger ``posewatch``)."""
    import logging

    logger = logging.getLogger(logger_name)
    levels = {"debug": logging.DEBUG, "info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}

    def sink(level, message):
        logger.log(levels.get(level, logging.INFO), message)

    set_log_sink(sink)
    return logger
