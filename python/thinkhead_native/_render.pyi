"""
OpenGL face renderer (GL loaded at run time; OSMesa dlopen()ed on demand).
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['FaceRenderer', 'HeadRenderer', 'MaterialKind', 'OSMesaContext', 'osmesa_library', 'osmesa_load_error', 'osmesa_warm_up', 'rgb_to_i420', 'vertex_normals']
class OSMesaContext:
    """
    An offscreen OSMesa OpenGL 3.3 context (current once made).
    """
    def __init__(self, width: typing.SupportsInt | typing.SupportsIndex = 1, height: typing.SupportsInt | typing.SupportsIndex = 1) -> None:
        ...
    def get_proc_address(self, name: str) -> int:
        ...
    def is_current(self) -> bool:
        ...
    def make_current(self) -> None:
        ...
    @property
    def profile(self) -> str:
        ...
class FaceRenderer:
    """
    Renders the face mesh into an offscreen framebuffer of the current context.
    """
    def __init__(self, get_proc_address: typing.Any, triangles: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], n_points: typing.SupportsInt | typing.SupportsIndex, caps: collections.abc.Sequence[tuple[typing.Annotated[numpy.typing.ArrayLike, numpy.int32], typing.SupportsInt | typing.SupportsIndex, typing.SupportsFloat | typing.SupportsIndex]], width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex, samples: typing.SupportsInt | typing.SupportsIndex = 0, background: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"] = [0.10000000149011612, 0.10999999940395355, 0.12999999523162842], skin: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"] = [0.8600000143051147, 0.6399999856948853, 0.5299999713897705], edge_aa: bool = True) -> None:
        ...
    def clear_texture(self) -> None:
        ...
    def draw_flat(self, xy: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], rgb: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], out: typing.Any = None) -> numpy.typing.NDArray[numpy.uint8]:
        """
        Debug scene: flat triangles (n, 3, 2) in pixels (x right, y down) of one colour over the background.
        """
    def fit_camera(self, points: typing.Annotated[numpy.typing.ArrayLike, numpy.float32]) -> None:
        ...
    def present(self, fb_width: typing.SupportsInt | typing.SupportsIndex, fb_height: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def release(self) -> None:
        ...
    def render(self, points: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], out: typing.Any = None) -> numpy.typing.NDArray[numpy.uint8]:
        """
        Draw a frame; read it into out (H, W, 3) uint8, top row first.
        """
    def render_only(self, points: typing.Annotated[numpy.typing.ArrayLike, numpy.float32]) -> None:
        """
        Draw a frame without reading it back (for a window).
        """
    def set_texture(self, image: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], uv: typing.Annotated[numpy.typing.ArrayLike, numpy.float32]) -> None:
        ...
    @property
    def edge_aa(self) -> bool:
        ...
    @property
    def gl_renderer(self) -> str:
        ...
    @property
    def gl_version(self) -> str:
        ...
    @property
    def has_camera(self) -> bool:
        ...
    @property
    def height(self) -> int:
        ...
    @property
    def n_points(self) -> int:
        ...
    @property
    def projection(self) -> numpy.typing.NDArray[numpy.float32]:
        ...
    @property
    def samples(self) -> int:
        ...
    @property
    def view(self) -> numpy.typing.NDArray[numpy.float32]:
        ...
    @property
    def width(self) -> int:
        ...
class MaterialKind:
    """
    How a mesh is shaded.
    
    Members:
    
      skin
    
      eye
    
      shaded
    
      unlit
    """
    __members__: typing.ClassVar[dict[str, MaterialKind]]
    eye: typing.ClassVar[MaterialKind]
    shaded: typing.ClassVar[MaterialKind]
    skin: typing.ClassVar[MaterialKind]
    unlit: typing.ClassVar[MaterialKind]
    @typing.overload
    def __eq__(self, other: MaterialKind) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: MaterialKind) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class HeadRenderer:
    """
    Renders several meshes with their own materials into an offscreen framebuffer.
    """
    def __init__(self, get_proc_address: typing.Any, width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex, samples: typing.SupportsInt | typing.SupportsIndex = 0, background: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"] = [0.10000000149011612, 0.10999999940395355, 0.12999999523162842]) -> None:
        ...
    def add_mesh(self, triangles: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], n_vertices: typing.SupportsInt | typing.SupportsIndex, uv: typing.Any, kind: MaterialKind, color: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], specular: typing.SupportsFloat | typing.SupportsIndex = 0.10000000149011612, alpha: typing.SupportsFloat | typing.SupportsIndex = 1.0, cull: bool = False) -> int:
        """
        Add a mesh; returns its index (meshes are drawn in this order, translucent ones last).
        """
    def present(self, fb_width: typing.SupportsInt | typing.SupportsIndex, fb_height: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def release(self) -> None:
        ...
    def render(self, vertices: collections.abc.Sequence[typing.Any], out: typing.Any = None) -> numpy.typing.NDArray[numpy.uint8]:
        """
        Draw a frame of every mesh's vertices (a list, None keeps a mesh's last); read it into out.
        """
    def render_only(self, vertices: collections.abc.Sequence[typing.Any]) -> None:
        """
        Draw a frame without reading it back (for a window).
        """
    def set_camera(self, view: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], projection: typing.Annotated[numpy.typing.ArrayLike, numpy.float32]) -> None:
        """
        Row-major 4x4 view and projection matrices (GL conventions).
        """
    def set_draw_count(self, mesh: typing.SupportsInt | typing.SupportsIndex, n: typing.SupportsInt | typing.SupportsIndex) -> None:
        """
        Draw only the mesh's first n triangles (more than it has: all).
        """
    def set_eye(self, mesh: typing.SupportsInt | typing.SupportsIndex, centre: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], gaze: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], iris_radius: typing.SupportsFloat | typing.SupportsIndex, pupil_radius: typing.SupportsFloat | typing.SupportsIndex, iris: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], pupil: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"]) -> None:
        ...
    def set_ids(self, on: bool) -> None:
        """
        On: render() draws the opaque meshes with their triangle numbers as colours (R the mesh's index + 1, G and B the triangle's index, low byte first; 0 where nothing is); exact without MSAA.
        """
    def set_normal_triangles(self, mesh: typing.SupportsInt | typing.SupportsIndex, triangles: typing.Annotated[numpy.typing.ArrayLike, numpy.int32]) -> None:
        """
        Compute the mesh's vertex normals from these triangles instead of the drawn ones (a level of detail).
        """
    def set_software(self, mesh: typing.SupportsInt | typing.SupportsIndex, on: bool) -> None:
        """
        On: a frame read back without MSAA or ids draws this opaque mesh (skin, shaded or unlit) on the CPU into what GL drew, the translucent meshes after it (faster for many tiny triangles).
        """
    def set_texture(self, image: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8]) -> None:
        """
        The skin's RGB texture (rows top first, v down).
        """
    def set_texture_level(self, level: typing.SupportsInt | typing.SupportsIndex, nearest: bool = False) -> None:
        """
        Sample one mipmap level bilinearly, or its nearest texel (cheaper); -1: trilinear over all levels.
        """
    def set_visible(self, mesh: typing.SupportsInt | typing.SupportsIndex, visible: bool) -> None:
        ...
    def software(self, mesh: typing.SupportsInt | typing.SupportsIndex) -> bool:
        """
        Whether set_software put the mesh on the CPU.
        """
    @property
    def gl_renderer(self) -> str:
        ...
    @property
    def gl_version(self) -> str:
        ...
    @property
    def height(self) -> int:
        ...
    @property
    def n_meshes(self) -> int:
        ...
    @property
    def samples(self) -> int:
        ...
    @property
    def width(self) -> int:
        ...
def osmesa_library() -> str:
    """
    The libOSMesa file that was opened.
    """
def osmesa_load_error() -> str:
    """
    '' if libOSMesa can be opened, else why not (opens it on first call).
    """
def osmesa_warm_up() -> None:
    """
    Open libOSMesa and make and free a 1x1 context (the GIL released): the one-time set-up of the software GL, ahead of the first renderer. Never raises.
    """
def rgb_to_i420(rgb: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], out: typing.Any = None) -> numpy.typing.NDArray[numpy.uint8]:
    """
    An (H, W, 3) uint8 RGB image as I420 (BT.601 limited range, ffmpeg's yuv420p): an (H * 3 / 2, W) uint8 array, the Y plane's H rows, then U and V (W/2 x H/2 each); W and H even. The GIL is released.
    """
def vertex_normals(points: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], triangles: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], sign: typing.SupportsFloat | typing.SupportsIndex = 1.0) -> numpy.typing.NDArray[numpy.float32]:
    """
    Area-weighted unit vertex normals (n, 3).
    """
