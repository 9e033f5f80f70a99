import numpy as np

__version__: str

def load_mesh(
    path: str, scale: float | None = None, size_m: float | None = None, density: float = 1000.0
) -> tuple[np.ndarray, np.ndarray, str]: ...
def builtin_names() -> list[str]: ...
def builtin_object(name: str, density: float = 1000.0) -> tuple[np.ndarray, np.ndarray, str]: ...
def sample_surface(
    vertices: np.ndarray, triangles: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
def map_pregrasps(
    vertices: np.ndarray,
    triangles: np.ndarray,
    com: list[float],
    max_radius: float,
    x: np.ndarray,
    param: str = "unbiased",
    tau_g: float = 0.1,
    standoff_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def stream_points(run_seed: int, object: str, indices: np.ndarray, k: int) -> np.ndarray: ...
