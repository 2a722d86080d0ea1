//! Gesture phases: label readers (UCI, ELAN, CSV), the learned phase classifier, F-scores.
