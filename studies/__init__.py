"""Studies reproducing the paper (MODEL.md section 8): run with ``python -m studies``."""
