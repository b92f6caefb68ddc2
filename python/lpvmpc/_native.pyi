"""Type stubs of the native module lpvmpc._native (the Rust extension)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_Array = npt.ArrayLike
_F64 = npt.NDArray[np.float64]

__version__: str

class SpecError(ValueError):
    """An invalid problem: ``field`` (keyword or TOML field), ``toml_field``, ``line``, ``kind``."""

    field: str
    toml_field: str
    line: Optional[int]
    kind: str

class CompileError(RuntimeError):
    """A compile failed (work limit, infeasible problem, failed certificate)."""

class TableError(ValueError):
    """Table bytes or file unusable (corrupt, truncated, wrong format)."""

class OutsideError(Exception):
    """ẑ is outside every region of the table."""

    max_violation: float

class SignatureError(Exception):
    """A signature check failed."""

class Problem:
    """A validated MPC problem (docs/spec.md). Keywords are the spec's fields."""

    def __init__(
        self,
        *,
        name: str = ...,
        norm: str = ...,
        horizon: int = ...,
        polya_degree: int = ...,
        input_degree: int = ...,
        vertex_penalty: float = ...,
        cost_bound: float = ...,
        A: Sequence[_Array] = ...,
        B: Sequence[_Array] = ...,
        E: Sequence[_Array] = ...,
        f: Sequence[_Array] = ...,
        state_lower: _Array = ...,
        state_upper: _Array = ...,
        state_A: _Array = ...,
        state_b: _Array = ...,
        input_lower: _Array = ...,
        input_upper: _Array = ...,
        input_A: _Array = ...,
        input_b: _Array = ...,
        terminal_lower: _Array = ...,
        terminal_upper: _Array = ...,
        terminal_A: _Array = ...,
        terminal_b: _Array = ...,
        terminal_method: str = ...,
        terminal_contraction: float = ...,
        terminal_max_iterations: int = ...,
        terminal_max_rows: int = ...,
        disturbance_lower: _Array = ...,
        disturbance_upper: _Array = ...,
        disturbance_A: _Array = ...,
        disturbance_b: _Array = ...,
        disturbance_vertices: _Array = ...,
        Q: _Array = ...,
        R: _Array = ...,
        P: Union[_Array, str] = ...,
        contraction: float = ...,
        z_ref: _Array = ...,
        u_ref: _Array = ...,
        exploration_lower: _Array = ...,
        exploration_upper: _Array = ...,
        scheduling_pieces: Sequence[Sequence[int]] = ...,
        scheduling_split: int = ...,
        tolerance_abs: float = ...,
        tolerance_rel: float = ...,
        max_regions: int = ...,
        precision: str = ...,
        max_rounding_violation: float = ...,
    ) -> None: ...
    @staticmethod
    def from_toml(path: _Path) -> Problem: ...
    @staticmethod
    def from_toml_str(text: str, name: str = "<string>") -> Problem: ...
    def to_toml(self) -> str: ...
    def save_toml(self, path: _Path) -> None: ...
    name: str
    nz: int
    nu: int
    ntheta: int
    nv: int
    horizon: int
    polya_degree: int
    input_degree: int
    norm: str
    vertex_penalty: float
    cost_bound: float
    spec_hash: str
    A: List[_F64]
    B: List[_F64]
    E: List[_F64]
    f: List[_F64]
    Q: _F64
    R: _F64
    P: _F64
    z_ref: _F64
    u_ref: _F64
    state_set: Tuple[_F64, _F64]
    input_set: Tuple[_F64, _F64]
    terminal_set: Tuple[_F64, _F64]
    pieces: List[_F64]

class Table:
    """A compiled table (read-only)."""

    @staticmethod
    def load(path: _Path) -> Table: ...
    @staticmethod
    def from_bytes(data: bytes) -> Table: ...
    def to_bytes(self) -> bytes: ...
    def save(self, path: _Path) -> None: ...
    nz: int
    nu: int
    ntheta: int
    input_degree: int
    pieces: int
    region_count: int
    law_count: int
    format_version: int
    precision: str
    region_tolerance: float
    spec_hash: str
    has_tree: bool
    has_values: bool
    approximation: List[Optional[Dict[str, float]]]
    rounding: List[Optional[Dict[str, float]]]
    signed: bool
    signature_key_id: Optional[str]
    report: Optional[Dict[str, Any]]
    def evaluate(self, z: _Array, theta: _Array, fallback: bool = False) -> _F64: ...
    def evaluate_batch(self, z: _Array, theta: _Array) -> Dict[str, np.ndarray]: ...
    def regions(self, piece: int = 0) -> List[Dict[str, Any]]: ...
    def monomials(self, piece: int = 0) -> npt.NDArray[np.int64]: ...
    def piece_vertices(self, piece: int = 0) -> _F64: ...
    def verify(self, problem: Problem, samples: int = 2000, seed: int = 1) -> Dict[str, Any]: ...
    def export_c(self, directory: _Path, prefix: str = "mpc_table") -> Tuple[str, str]: ...
    def sign(self, key: _Path) -> Table: ...
    def verify_signature(self, public_key: _Path) -> bool: ...
    def partition_polygons(
        self, piece: int = 0, space: str = "zhat", theta: Optional[_Array] = None
    ) -> Dict[str, Any]: ...

def compile(
    problem: Problem,
    *,
    tree: bool = True,
    row_screening: bool = True,
    max_stage_rows: int = ...,
    max_memory: float = ...,
    max_work: float = ...,
    max_box_corners: int = ...,
    certify: bool = False,
    accept_bound: bool = False,
    work_dir: Optional[_Path] = None,
    resume: bool = False,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> Table: ...
def simulate(
    table: Table,
    problem: Problem,
    z0: _Array,
    theta_sequence: Union[_Array, str],
    disturbance: Union[None, _Array, str] = None,
    steps: Optional[int] = None,
    seed: int = 1,
    fallback: bool = False,
    plant: Optional[Callable[[_F64, _F64, _F64, int], _Array]] = None,
) -> Dict[str, Any]: ...
def keygen(path: _Path) -> str: ...
