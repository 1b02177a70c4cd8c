"""Palettes, label grids, map tensors, array layouts and visual label maps (numpy only)."""

from plmd_cli.labelmap.convert import (
    UnmatchedColorsError,
    labels_from_parts,
    labels_to_rgb,
    labels_to_tensor,
    obstacle_rgb,
    observed_mask,
    remap_labels,
    resize_nearest,
    rgb_to_labels,
    semantic_rgb,
    tensor_to_labels,
)
from plmd_cli.labelmap.io import (
    read_image_rgb,
    read_label_map,
    read_map_tensor,
    write_label_map,
    write_map_tensor,
)
from plmd_cli.labelmap.layouts import (
    Layout,
    LayoutArray,
    canonical_category,
    category_labels,
    detect_layout,
    get_layout,
    layout_from_dict,
    list_layouts,
    partial_to_labels,
    read_layout_array,
)
from plmd_cli.labelmap.palette import (
    CATEGORY_BASE,
    DEFAULT_PALETTE,
    FREE,
    OBSTACLE,
    UNKNOWN,
    Palette,
    list_palettes,
    load_palette,
    load_recorded_palette,
    palette_from_dict,
)

__all__ = [
    "CATEGORY_BASE", "DEFAULT_PALETTE", "FREE", "OBSTACLE", "UNKNOWN", "Layout", "LayoutArray", "Palette",
    "canonical_category", "category_labels", "detect_layout", "get_layout", "layout_from_dict", "list_layouts",
    "partial_to_labels", "read_layout_array",
    "UnmatchedColorsError", "labels_from_parts", "labels_to_rgb", "labels_to_tensor",
    "list_palettes", "load_palette", "load_recorded_palette", "obstacle_rgb", "observed_mask", "palette_from_dict",
    "read_image_rgb", "read_label_map", "read_map_tensor", "remap_labels", "resize_nearest", "rgb_to_labels",
    "semantic_rgb", "tensor_to_labels", "write_label_map", "write_map_tensor",
]
