"""Support: generated C compiled into shared libraries, cached on disk by content hash.

Modules: :mod:`.compiler`, :mod:`.build_cache`, :mod:`.compiled_function`
(CasADi functions called as C through ctypes).
"""
