"""Exceptions raised by casadi_tyre; each message names the offending input and its valid range."""


class CasadiTyreError(Exception):
    """Base class of every error this library raises on purpose."""


class ParameterError(CasadiTyreError, ValueError):
    """A parameter, option or input is unknown or outside its valid range."""


class ModelDomainError(CasadiTyreError, ValueError):
    """The state left the domain where the model is defined (e.g. a string stretched straight)."""


class SolverError(CasadiTyreError, RuntimeError):
    """A solver failed or did not converge; carries its status and iteration count."""

    def __init__(self, message: str, status: str = "", iterations: int = -1, case: str = ""):
        super().__init__(message)
        self.status = status
        self.iterations = iterations
        self.case = case


def guarded(call, name: str, case: str):
    """``call()`` of a structured solver's iterations: a singular linear system (numpy's LinAlgError) becomes
    a :class:`SolverError` (status "SingularMatrix") naming ``name``, and a SolverError gets ``case``."""
    import numpy as np

    try:
        return call()
    except np.linalg.LinAlgError as exc:
        raise SolverError(f"{name}: singular linear system ({exc})", status="SingularMatrix", case=case) from None
    except SolverError as exc:
        exc.case = exc.case or case
        raise
