"""Deployment: the robot-side controller (``Controller``, ``Reading``: numpy and onnxruntime only)
and, in ``hero_sumo.deploy.export``, the export of a run to ONNX (needs torch; imported only there)."""

from hero_sumo.deploy.controller import Controller, Reading

__all__ = ["Controller", "Reading"]
