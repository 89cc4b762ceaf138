"""Suite-wide settings: BLAS single-threaded (importing tools sets it, before numpy is imported)."""
import tools  # noqa: F401 (tools/__init__.py: BLAS_THREADS)
