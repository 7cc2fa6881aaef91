"""Interactive 3-D scenes for the lectures, on pyvista (offscreen) and ipywidgets.

One way to build a scene: :class:`Scene` holds the plotter, the meshes and the controls;
:meth:`Scene.show` picks the backend (live ``ipywidgets.Image`` in a kernel, a static PNG
elsewhere), :meth:`Scene.export_html` writes rotatable vtk.js, :meth:`Scene.update`
moves points and normals in place and :meth:`Scene.screenshot` returns the RGB frame.
The scene builders below use vrmath's own functions for every rotation.

Importing this package does not import pyvista or VTK; building a scene does.
"""
from .deform import BlendShapeScene, GltfSkinScene, SkinningScene, load_face, shared_data_root
from .imu import ImuScene, load_imu, simulated_recording
from .mvp import MVPScene, clip_to_ndc, clip_triangles
from .rotations import (
    EulerScene,
    InterpolationScene,
    angular_speed,
    axis_from_angles,
    gimbal_orientations,
    interpolation_paths,
)
from .scene import BACKENDS, Scene, frame_stats, in_kernel

__all__ = [
    "Scene", "BACKENDS", "in_kernel", "frame_stats",
    "EulerScene", "InterpolationScene", "MVPScene", "clip_to_ndc", "clip_triangles",
    "SkinningScene", "GltfSkinScene", "BlendShapeScene", "load_face", "shared_data_root",
    "ImuScene", "load_imu", "simulated_recording",
    "gimbal_orientations", "interpolation_paths", "angular_speed", "axis_from_angles",
]
