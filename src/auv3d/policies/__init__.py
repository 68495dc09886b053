"""Learned policies: the NumPy runtime of a trained agent and its ONNX export."""
