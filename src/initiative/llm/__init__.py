"""The LLM layer: one client for OpenAI-compatible endpoints, with checked structured outputs and a disk cache.

    from initiative.llm import client_from_settings, LLMError
    llm = client_from_settings({"cache_dir": "llm-cache"})      # None when nothing is configured
    answer = llm.chat_json(messages, schemas.HUMAN_DECISION)    # dict that satisfies the schema
    try: ...
    except LLMError: ...                                         # apply your documented fallback, count it

:class:`LLMFatalError` (bad key, unknown model, endpoint down) is deliberately not an
:class:`LLMError`: it stops the run instead of turning every later call into a fallback.
"""

from . import schemas
from .cache import DiskCache, cache_key
from .client import (
    DEFAULT_EMBEDDING_MODEL,
    DEFAULT_MODEL,
    LLMCacheMiss,
    LLMCacheOnlyMiss,
    LLMClient,
    LLMError,
    LLMFatalError,
    client_from_settings,
    default_cache_dir,
    public_endpoint,
)
from .validation import SchemaError, SchemaViolation, validate

__all__ = [
    "DEFAULT_EMBEDDING_MODEL",
    "DEFAULT_MODEL",
    "DiskCache",
    "LLMCacheMiss",
    "LLMCacheOnlyMiss",
    "LLMClient",
    "LLMError",
    "LLMFatalError",
    "SchemaError",
    "SchemaViolation",
    "cache_key",
    "client_from_settings",
    "default_cache_dir",
    "public_endpoint",
    "schemas",
    "validate",
]
