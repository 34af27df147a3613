"""openad_gym.data: labelled clouds of procedural objects (full shape and partial views), the
3D AffordanceNet and OpenAD file formats, and the data set builder."""

from openad_gym.data.clouds import Cloud, ViewConfig, full_shape_cloud, partial_view_clouds
from openad_gym.data.formats import (
    CloudSample,
    OpenADDataset,
    ShapeClouds,
    read_affordancenet,
    read_clouds,
    read_openad,
    write_split,
)

__all__ = [
    "Cloud", "ViewConfig", "full_shape_cloud", "partial_view_clouds", "CloudSample", "OpenADDataset",
    "ShapeClouds", "read_affordancenet", "read_clouds", "read_openad", "write_split",
]
