"""Unitree G1: model files composed with MjSpec, constants, and the joint table."""

from . import constants
from .assets import G1AssetsNotFound, g1_model_dir, g1_xml_path
from .model import G1ModelMismatch, build_g1_spec

__all__ = ["constants", "G1AssetsNotFound", "g1_model_dir", "g1_xml_path", "G1ModelMismatch", "build_g1_spec"]
