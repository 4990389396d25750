"""A whole head for the face motion: a CC0 MakeHuman head with eyes, lashes, teeth, tongue and the
52 ARKit Face Units (see ASSET.md), and the mapping of the 468 tracked points onto it."""

from .asset import ARKIT_NAMES, HeadAsset, HeadPart, Registration, default_asset_path, load_head_asset

__all__ = ["ARKIT_NAMES", "HeadAsset", "HeadPart", "Registration", "default_asset_path", "load_head_asset"]
