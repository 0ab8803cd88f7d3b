"""The front-end on the raw (annular) image: detection, KLT tracking and the semantic gate."""

from semvo.frontend.detector import DetectorConfig, FeatureDetector, erode_mask
from semvo.frontend.semantic_gate import (
    GateResult,
    MotionProbation,
    PolicyMode,
    SemanticGate,
    SemanticGateConfig,
    sample_label_sets,
)
from semvo.frontend.tracker import FeatureTracker, PreparedImage, TrackerConfig
from semvo.frontend.tracks import Tracks

__all__ = [
    "DetectorConfig", "FeatureDetector", "FeatureTracker", "GateResult", "MotionProbation", "PolicyMode",
    "PreparedImage", "SemanticGate", "SemanticGateConfig", "TrackerConfig", "Tracks", "erode_mask",
    "sample_label_sets",
]
