"""One client for every LLM call of the project: OpenAI-compatible endpoints, checked answers, a disk cache.

Every call goes through :meth:`LLMClient.chat_json` (structured outputs with a JSON schema)
or :meth:`LLMClient.embed`. A call is answered from the cache when the same request was
answered before; otherwise it is sent with the official ``openai`` SDK (OpenAI itself, or
any server that speaks its API: Ollama, vLLM, llama.cpp ``llama-server``), the answer is
parsed and checked against the schema (and the caller's ``validate``), and retried with
backoff when the endpoint fails or the answer does not check. When every attempt fails
the call raises :class:`LLMError` and the caller applies its documented fallback (which
the caller counts). Accounting for the results file comes from :meth:`LLMClient.stats`.

Two conditions stop a run instead of being absorbed by fallbacks, because every later call
would fail the same way: the endpoint rejects the credentials or does not know the model
(HTTP 401/403/404), or the endpoint is down: ``max_consecutive_failures`` (5) consecutive
queries failed on every attempt with a connection error, a timeout or an HTTP 5xx, or every
request for ``max_failing_seconds`` (120 s, at least two timeouts) failed that way. Both raise
:class:`LLMFatalError`, which is *not* an :class:`LLMError`.

Every query that raised :class:`LLMError` is counted with the kind of its last error
(``failure_reasons`` in :meth:`LLMClient.stats`): the run's validity check
(:mod:`initiative.llm.validity`) reads those counts.

The API key is handed to the SDK and used to redact error messages; it is never put in a
cache file, in :meth:`stats`, in a log line or in an exception message.
"""

from __future__ import annotations

import json
import os
import random
import re
import threading
import time
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence
from urllib.parse import urlsplit, urlunsplit

import numpy as np

from ..errors import InitiativeError, UsageError
from .cache import DiskCache, cache_key
from .validation import SchemaViolation, validate as validate_schema

DEFAULT_MODEL = "gpt-4o-mini"
DEFAULT_EMBEDDING_MODEL = "text-embedding-3-small"
OPENAI_DEFAULT_URL = "https://api.openai.com/v1"
ENV_MODEL = "INITIATIVE_LLM_MODEL"
ENV_CACHE = "INITIATIVE_LLM_CACHE"
ENV_CACHE_ONLY = "INITIATIVE_LLM_CACHE_ONLY"
ENV_TIMEOUT = "INITIATIVE_LLM_TIMEOUT"
ENV_MAX_TOKENS = "INITIATIVE_LLM_MAX_TOKENS"
ENV_BACKOFF = "INITIATIVE_LLM_BACKOFF"
ENV_RETRIES = "INITIATIVE_LLM_RETRIES"
ENV_MAX_FALLBACK = "INITIATIVE_LLM_MAX_FALLBACK"
DEFAULT_MAX_FALLBACK = 0.01  # share of a role's queries that may fall back before a run is invalid
DEFAULT_MAX_FAILING_SECONDS = 120.0
# An answer longer than this many characters per output token of its cap is refused ("too_long"): no tokenizer
# writes 16 characters a token, so such an answer did not come from the model under its cap (a misbehaving
# proxy, a 2 MB page), and it must not reach a cache file or a ledger.
MAX_CHARS_PER_TOKEN = 16
# Output-token cap sent with every chat request, per purpose (the schema's name). Without one a
# small local model once wrote a 3,700-token rationale (5 minutes on 2 cores) before its grammar
# closed the JSON. The caps leave several times the room a valid answer needs: a decision and a
# sentence or two of rationale; a list of predicted moves; one segment per move of a whole day.
DEFAULT_MAX_TOKENS = {"human_decision_observe_redirect": 300, "check": 300, "predict_relocations": 1500,
                      "curate_day": 6000}
FALLBACK_MAX_TOKENS = 2000  # purposes not listed above
# Placeholder sent to a local server when no key is configured (Ollama, vLLM and llama.cpp ignore it).
NO_KEY = "no-key-configured"
EMBED_BATCH = 128


class LLMError(InitiativeError):
    """No usable answer for one call (endpoint failing after retries, answers that never check, cache miss in
    cache-only mode). Callers catch it and apply their documented, counted fallback.

    ``reason`` is the kind of the last error (``http_500``, ``invalid_json``, ``schema``, ``cache_miss``, ...)."""

    reason = "error"

    def __init__(self, message: str = "", reason: str | None = None):
        super().__init__(message)
        if reason is not None:
            self.reason = reason


def _endpoint_down(kind: str) -> bool:
    """An attempt that says nothing answered: no connection, no answer in time, or a server error."""
    return kind in ("connection", "timeout") or (kind.startswith("http_5") and len(kind) == 8)


class LLMCacheMiss(LLMError):
    """The request is not in the cache and the client may not (or cannot) ask an endpoint."""

    reason = "cache_miss"


class LLMFatalError(InitiativeError):
    """The endpoint cannot be used at all (bad key, unknown model or path, unreachable): the run stops."""


class LLMCacheOnlyMiss(LLMFatalError):
    """A request missing from the cache in cache-only mode: the run stops, since --llm-cache-only promises a
    replay of recorded answers, not a run of fallbacks."""


class _BadAnswer(Exception):
    def __init__(self, kind: str, detail: str):
        super().__init__(detail)
        self.kind = kind


class _Transport(Exception):
    def __init__(self, kind: str, detail: str, retry_after: float | None = None, retryable: bool = True):
        super().__init__(detail)
        self.kind = kind
        self.retry_after = retry_after
        self.retryable = retryable


def check_base_url(url: object, source: str = "--llm-base-url") -> str:
    """An endpoint URL the SDK can use: http or https with a host (a ``file:`` URL once took 61 s to fail as
    "unreachable", ``http://[::1`` a traceback); UsageError naming ``source`` otherwise."""
    if not isinstance(url, str) or not url.strip():
        raise UsageError(f"{source}: must be an http(s) URL, got {url!r}")
    if any(ord(c) < 32 or c.isspace() for c in url):
        raise UsageError(f"{source} {url!r}: a URL has no spaces or control characters")
    try:
        parts = urlsplit(url)
        parts.port  # noqa: B018 - raises ValueError on a port that is not a number in range
    except ValueError as exc:
        raise UsageError(f"{source} {url!r}: not a URL ({exc})") from None
    if parts.scheme.lower() not in ("http", "https"):
        raise UsageError(f"{source} {url!r}: only http:// and https:// endpoints are supported"
                         + (f", not {parts.scheme}:" if parts.scheme else ""))
    if not parts.hostname:
        raise UsageError(f"{source} {url!r}: no host")
    return url


def public_endpoint(base_url: str | None) -> str:
    """The endpoint as it may be written to results: no user:password part, no query string."""
    if not base_url:
        return OPENAI_DEFAULT_URL
    parts = urlsplit(base_url)
    host = parts.hostname or ""
    if parts.port:
        host = f"{host}:{parts.port}"
    return urlunsplit((parts.scheme, host, parts.path, "", ""))


def _counter() -> Counter:
    return Counter()


class LLMClient:
    """Chat (JSON-schema structured outputs) and embedding calls with retries and an on-disk cache.

    ``endpoint`` is configured by ``base_url`` and/or ``api_key``; with neither, the client can
    only replay its cache. ``cache_only`` forbids endpoint calls even when one is configured,
    so a replay can never spend money by accident.
    """

    def __init__(
        self,
        *,
        model: str = DEFAULT_MODEL,
        base_url: str | None = None,
        api_key: str | None = None,
        cache_dir: str | os.PathLike | None = None,
        cache_only: bool = False,
        timeout: float = 60.0,
        max_retries: int = 4,
        backoff: float = 1.0,
        max_consecutive_failures: int = 5,
        max_failing_seconds: float = DEFAULT_MAX_FAILING_SECONDS,
        max_tokens: int | Mapping[str, int] | None = None,
        max_fallback: float = DEFAULT_MAX_FALLBACK,
        sleep: Callable[[float], None] = time.sleep,
    ):
        if timeout <= 0:
            raise UsageError(f"LLM timeout must be > 0 seconds, got {timeout}")
        if max_retries < 0:
            raise UsageError(f"LLM max_retries must be >= 0, got {max_retries}")
        if backoff < 0:
            raise UsageError(f"LLM backoff must be >= 0 seconds, got {backoff}")
        if max_consecutive_failures < 1 or max_failing_seconds <= 0:
            raise UsageError("LLM max_consecutive_failures must be >= 1 and max_failing_seconds > 0")
        if not 0 <= max_fallback <= 1:
            raise UsageError(f"LLM max_fallback must be a share between 0 and 1, got {max_fallback}")
        # the run's policy, carried by its client: the share of a role's queries that may fall back
        self.max_fallback = float(max_fallback)
        self.max_tokens = _max_tokens(max_tokens)
        if cache_only and cache_dir is None:
            raise UsageError("cache-only mode needs a cache directory (--llm-cache DIR or $INITIATIVE_LLM_CACHE)")
        self.model = model
        self.base_url = base_url or None
        self.has_endpoint = bool(base_url or api_key)
        self._api_key = api_key or (NO_KEY if base_url else None)
        self.cache = DiskCache(cache_dir) if cache_dir is not None else None
        self.cache_only = bool(cache_only)
        self.timeout = float(timeout)
        self.max_retries = int(max_retries)
        self.backoff = float(backoff)
        self.max_consecutive_failures = int(max_consecutive_failures)
        # at least two attempts' worth of timeouts, so that a slow model with a long timeout is not stopped by one
        self.max_failing_seconds = max(float(max_failing_seconds), 2 * self.timeout)
        self._failing_since: float | None = None  # monotonic time of the first failed attempt of a down streak
        self._sleep = sleep
        self._jitter = random.Random(0)  # timing only; never affects an answer
        self._sdk_client: Any = None
        self._lock = threading.Lock()
        self._consecutive_unreachable = 0
        self._total: Counter = _counter()
        self._by_purpose: dict[str, Counter] = {}
        self._errors: Counter = _counter()
        self._horizon: dict[str, int] = {}  # purpose -> the most queries the run makes for it (bound_queries)
        self._given_up: dict[str, int] = {}  # purpose -> its failures when calling stopped

    def __repr__(self) -> str:  # never shows the key
        return (f"LLMClient(model={self.model!r}, endpoint={self.endpoint!r}, cache={self.cache_dir!r}, "
                f"cache_only={self.cache_only})")

    def __getstate__(self) -> dict:
        """Picklable for worker processes, but never with the key: a copy re-reads $OPENAI_API_KEY.

        A copy counts its own calls; merge the copies' :meth:`stats` if you fan out.
        """
        state = {k: v for k, v in self.__dict__.items() if k not in ("_api_key", "_sdk_client", "_lock")}
        key = self._api_key
        state["_key_source"] = ("none" if key is None else "placeholder" if key == NO_KEY
                                else "env" if key == os.environ.get("OPENAI_API_KEY") else "explicit")
        return state

    def __setstate__(self, state: dict) -> None:
        source = state.pop("_key_source", "none")
        self.__dict__.update(state)
        self._api_key = {"placeholder": NO_KEY, "env": os.environ.get("OPENAI_API_KEY")}.get(source)
        self._sdk_client = None
        self._lock = threading.Lock()

    # -- configuration ---------------------------------------------------------------------
    @property
    def endpoint(self) -> str | None:
        return public_endpoint(self.base_url) if self.has_endpoint else None

    @property
    def cache_dir(self) -> str | None:
        return str(self.cache.root) if self.cache is not None else None

    @property
    def can_call(self) -> bool:
        return self.has_endpoint and not self.cache_only

    def _sdk(self) -> Any:
        if self._sdk_client is None:
            try:
                import openai
            except ImportError as exc:  # pragma: no cover - a declared dependency
                raise LLMFatalError(f"the openai package is needed for LLM calls: {exc}") from None
            if self._api_key is None:
                raise LLMFatalError("no API key for the LLM endpoint in this process (set OPENAI_API_KEY)")
            # The SDK's own retries are off: this client retries itself so that it can count and
            # also retry answers that fail their schema.
            self._sdk_client = openai.OpenAI(api_key=self._api_key, base_url=self.base_url, timeout=self.timeout,
                                             max_retries=0)
        return self._sdk_client

    def _redact(self, text: str) -> str:
        key = self._api_key
        if key and key != NO_KEY:
            text = text.replace(key, "***")
        return re.sub(r"\bsk-[A-Za-z0-9_\-*.]{4,}", "sk-***", text)

    # -- accounting ------------------------------------------------------------------------
    def _count(self, purpose: str, **inc: int) -> None:
        with self._lock:
            p = self._by_purpose.setdefault(purpose, _counter())
            for k, v in inc.items():
                if v:
                    p[k] += v
                    self._total[k] += v

    def _error(self, purpose: str, kind: str) -> None:
        with self._lock:
            self._errors[kind] += 1
            self._by_purpose.setdefault(purpose, _counter())[f"error:{kind}"] += 1

    def _fail(self, purpose: str, reason: str) -> None:
        """One query that raised, counted with the kind of its last error."""
        with self._lock:
            p = self._by_purpose.setdefault(purpose, _counter())
            p["failures"] += 1
            p[f"failed:{reason}"] += 1
            self._total["failures"] += 1

    def stats(self) -> dict:
        """Per-run accounting for ``results.json``: how many queries, how many went to the endpoint, tokens.

        ``queries`` = ``cache_hits`` + ``cache_misses``; ``calls`` are requests actually sent
        (retries included), so a run replayed from the cache reports ``calls == 0``; ``failures``
        are queries that raised, and ``failure_reasons`` counts them by the kind of their last error.
        """
        keys = ("queries", "cache_hits", "cache_misses", "calls", "retries", "failures", "schema_failures",
                "prompt_tokens", "completion_tokens", "cached_prompt_tokens", "cached_completion_tokens")
        with self._lock:
            total = {k: int(self._total[k]) for k in keys}
            total["request_seconds"] = round(self._total["request_ms"] / 1000.0, 3)
            by_purpose = {}
            reasons: Counter = Counter()
            for name, c in sorted(self._by_purpose.items()):
                entry = {k: int(c[k]) for k in keys if c[k]}
                errs = {k.split(":", 1)[1]: int(v) for k, v in c.items() if k.startswith("error:")}
                if errs:
                    entry["errors"] = dict(sorted(errs.items()))
                fails = {k.split(":", 1)[1]: int(v) for k, v in c.items() if k.startswith("failed:")}
                if fails:
                    entry["failure_reasons"] = dict(sorted(fails.items()))
                    reasons.update(fails)
                by_purpose[name] = entry
            errors = dict(sorted((k, int(v)) for k, v in self._errors.items()))
        return {
            "model": self.model,
            "endpoint": self.endpoint,
            "cache_dir": self.cache_dir,
            "cache_only": self.cache_only,
            **total,
            "errors": errors,
            "failure_reasons": dict(sorted(reasons.items())),
            "gave_up": self.given_up(),
            "cache_corrupt": self.cache.corrupt if self.cache else 0,
            "cache_write_errors": self.cache.write_errors if self.cache else 0,
            "by_purpose": by_purpose,
        }

    # -- the fallback limit -------------------------------------------------------------------
    def bound_queries(self, purpose: str, max_queries: int) -> None:
        """Declare the most queries the run will make for ``purpose`` (e.g. Plain LLM: one per acting tick).

        With a bound, the client stops calling the endpoint for that purpose once its failed queries exceed
        ``max_fallback`` of the bound: the run's fallback share can then no longer come back under
        ``--llm-max-fallback``, so the run is invalid whatever later calls answer, and each later query of
        that purpose that the cache cannot answer fails at once (reason ``gave_up``, counted as a fallback)
        instead of costing ``max_retries + 1`` failing calls. Without a bound nothing changes.
        """
        if isinstance(max_queries, bool) or not isinstance(max_queries, int) or max_queries < 0:
            raise UsageError(f"LLM query bound for {purpose!r} must be an integer >= 0, got {max_queries!r}")
        with self._lock:
            self._horizon[purpose] = max_queries
        self._check_give_up(purpose)

    def _check_give_up(self, purpose: str) -> None:
        with self._lock:
            bound = self._horizon.get(purpose)
            failures = int(self._by_purpose.get(purpose, _counter())["failures"])
            if bound is not None and purpose not in self._given_up and failures > self.max_fallback * bound:
                self._given_up[purpose] = failures

    def given_up(self) -> dict[str, int]:
        """Purpose -> its failed queries when the client stopped calling for it (see :meth:`bound_queries`)."""
        with self._lock:
            return dict(self._given_up)

    # -- the retry loop shared by chat and embeddings ---------------------------------------
    def max_tokens_for(self, purpose: str) -> int:
        """The output-token cap sent for one purpose (see DEFAULT_MAX_TOKENS)."""
        return int(self.max_tokens.get(purpose, self.max_tokens.get("*", FALLBACK_MAX_TOKENS)))

    def _miss_error(self, purpose: str, key: str, kind: str, problem: str | None = None) -> LLMError | LLMFatalError:
        """The error for a request the cache cannot answer; ``problem`` says why its entry there is unusable."""
        if problem is not None and self.cache is not None:
            what = (f"{purpose}: request {key[:12]} is in the LLM cache, but its entry {self.cache.path(kind, key)} "
                    f"is corrupt: {problem}")
            if self.cache_only:
                return LLMCacheOnlyMiss(f"{what} (cache-only mode); delete it and fill the cache again with a run "
                                        "against an endpoint, or drop --llm-cache-only")
            return LLMCacheMiss(f"{what}, and no LLM endpoint is configured to ask again; set OPENAI_API_KEY or "
                                "--llm-base-url")
        where = f"in {self.cache_dir}" if self.cache else "(no cache configured)"
        if self.cache_only:
            return LLMCacheOnlyMiss(f"{purpose}: request {key[:12]} is not in the LLM cache {where} (cache-only "
                                    "mode: every answer must come from the cache); fill the cache with a run "
                                    "against an endpoint, or drop --llm-cache-only")
        return LLMCacheMiss(f"{purpose}: request {key[:12]} is not in the LLM cache {where} and no LLM endpoint "
                            "is configured; set OPENAI_API_KEY or --llm-base-url to ask an endpoint")

    def _attempts(self, purpose: str, send: Callable[[], Any], check: Callable[[Any], Any]) -> Any:
        """Send until an answer checks; raise LLMError (or LLMFatalError) when it never does.

        An attempt that ends in a connection error, a timeout or HTTP 5xx says the endpoint is down.
        A query whose every attempt says so extends the down streak; any answer at all (even one
        that fails its schema) ends it. The run stops when the streak reaches
        ``max_consecutive_failures`` queries or lasts ``max_failing_seconds``.
        """
        last, last_kind = "no attempt", "error"
        all_down = True
        for attempt in range(self.max_retries + 1):
            if attempt:
                self._count(purpose, retries=1)
            self._count(purpose, calls=1)
            t0 = time.perf_counter()
            started = time.monotonic()
            try:
                raw = send()
            except _Transport as exc:
                self._count(purpose, request_ms=int(1000 * (time.perf_counter() - t0)))
                self._error(purpose, exc.kind)
                last, last_kind = f"{exc.kind}: {self._redact(str(exc))}", exc.kind
                if _endpoint_down(exc.kind):
                    if self._failing_since is None:
                        self._failing_since = started
                    failing = time.monotonic() - self._failing_since
                    if failing >= self.max_failing_seconds:
                        self._fail(purpose, exc.kind)
                        raise LLMFatalError(
                            f"LLM endpoint {self.endpoint} {self._down_word(exc.kind)}: every request for "
                            f"{failing:.0f} s failed (last: {last}); check --llm-base-url / OPENAI_BASE_URL, "
                            "the server, and --llm-timeout")
                else:
                    all_down = False
                    self._failing_since = None
                if not exc.retryable:
                    break
                if attempt < self.max_retries:
                    delay = min(self.backoff * (2 ** attempt), 30.0) * (0.5 + 0.5 * self._jitter.random())
                    if exc.retry_after is not None:
                        delay = max(delay, min(exc.retry_after, 60.0))
                    if delay > 0:
                        self._sleep(delay)
                continue
            self._count(purpose, request_ms=int(1000 * (time.perf_counter() - t0)))
            all_down = False
            self._failing_since = None
            self._consecutive_unreachable = 0
            try:
                result = check(raw)
            except _BadAnswer as exc:
                self._count(purpose, schema_failures=1)
                self._error(purpose, exc.kind)
                last, last_kind = f"{exc.kind}: {self._redact(str(exc))}", exc.kind
                continue
            return result
        self._fail(purpose, last_kind)
        self._check_give_up(purpose)
        if all_down:
            self._consecutive_unreachable += 1
            if self._consecutive_unreachable >= self.max_consecutive_failures:
                raise LLMFatalError(f"LLM endpoint {self.endpoint} {self._down_word(last_kind)}: "
                                    f"{self._consecutive_unreachable} consecutive queries failed on all "
                                    f"{self.max_retries + 1} attempts each (last: {last}); check --llm-base-url / "
                                    "OPENAI_BASE_URL, the server, and --llm-timeout")
        else:
            self._consecutive_unreachable = 0
        raise LLMError(f"{purpose}: no valid answer from {self.endpoint} after {self.max_retries + 1} attempt(s) "
                       f"(last: {last})", reason=last_kind)

    @staticmethod
    def _down_word(kind: str) -> str:
        return "unreachable" if kind == "connection" else "not answering" if kind == "timeout" else "failing"

    def _post(self, fn: Callable[[], Any]) -> Any:
        """Run one SDK request, translating its exceptions into retryable / fatal conditions."""
        import openai

        try:
            return fn()
        except openai.APITimeoutError as exc:
            raise _Transport("timeout", f"no answer within {self.timeout:g} s") from exc
        except openai.APIConnectionError as exc:
            raise _Transport("connection", str(exc) or type(exc).__name__) from exc
        except openai.APIStatusError as exc:
            code = exc.status_code
            msg = self._redact(str(getattr(exc, "message", "") or exc))
            if code in (401, 403, 404):
                hint = {401: "check OPENAI_API_KEY", 403: "the key may not use this model",
                        404: "check the model name and the base URL (it usually ends in /v1)"}[code]
                raise LLMFatalError(f"LLM endpoint {self.endpoint} answered HTTP {code} for model {self.model!r} "
                                    f"({hint}): {msg}") from None
            retry_after = None
            try:
                retry_after = float(exc.response.headers.get("retry-after"))
            except (TypeError, ValueError, AttributeError):
                pass
            retryable = code in (408, 409, 429) or code >= 500
            raise _Transport(f"http_{code}", msg, retry_after, retryable) from exc
        except openai.APIResponseValidationError as exc:
            raise _Transport("bad_response", self._redact(str(exc))) from exc
        except ValueError as exc:  # a 200 whose body is not JSON (a proxy's error page, a broken server)
            raise _Transport("bad_response", f"the endpoint's answer is not JSON ({exc})") from exc

    # -- chat ----------------------------------------------------------------------------
    def chat_json(self, messages: list[dict], schema: dict, *, temperature: float = 0.0, sample: int = 0,
                  validate: Callable[[dict], None] | None = None, purpose: str | None = None) -> dict:
        """Ask for an answer in the JSON format ``schema`` (the whole ``{"name", "strict", "schema"}`` object).

        Sends ``response_format={"type": "json_schema", "json_schema": schema}``; the answer
        must parse as JSON, satisfy ``schema["schema"]`` and pass ``validate`` (which raises
        ``ValueError`` for semantic problems). ``sample`` only distinguishes cache entries, so
        several samples of one prompt at ``temperature > 0`` can be kept. ``purpose`` labels the
        accounting (default: the schema's name).
        """
        if not isinstance(schema, Mapping) or not isinstance(schema.get("schema"), Mapping) or "name" not in schema:
            raise UsageError("chat_json needs the whole response-format object {'name', 'strict', 'schema'}")
        purpose = purpose or str(schema["name"])
        request = {"model": self.model, "messages": list(messages),
                   "response_format": {"type": "json_schema", "json_schema": dict(schema)},
                   "temperature": float(temperature)}
        key = cache_key({"kind": "chat", **request, "sample": int(sample)})
        # The cap is sent but is not part of the cache key: an answer that completed under one cap is the
        # same answer under another (a cut-off one is never cached), and recorded caches stay valid.
        sent = {**request, "max_tokens": self.max_tokens_for(purpose)}
        self._count(purpose, queries=1)

        limit = max(4096, MAX_CHARS_PER_TOKEN * self.max_tokens_for(purpose))

        def check_content(content: Any) -> dict:
            if not isinstance(content, str):
                raise _BadAnswer("empty", "the answer has no text content")
            if len(content) > limit:
                raise _BadAnswer("too_long", f"the answer has {len(content)} characters, more than {limit} "
                                 f"({MAX_CHARS_PER_TOKEN} per token of the {self.max_tokens_for(purpose)}-token cap)")
            try:
                answer = json.loads(content)
            except json.JSONDecodeError as exc:
                raise _BadAnswer("invalid_json", f"answer is not JSON ({exc.msg} at {exc.pos}): {content[:80]!r}")
            try:
                validate_schema(answer, schema["schema"])
            except SchemaViolation as exc:
                raise _BadAnswer("schema", str(exc))
            if validate is not None:
                try:
                    validate(answer)
                except ValueError as exc:
                    raise _BadAnswer("validate", str(exc))
            return answer

        problem = None  # why the cache's entry for this request cannot be used, if it has one
        if self.cache is not None:
            entry, problem = self.cache.read("chat", key)
            if entry is not None:
                try:
                    answer = check_content(entry.get("content"))
                    prompt_tokens, completion_tokens = _cached_usage(entry)
                except _BadAnswer as exc:
                    self._error(purpose, f"cache_{exc.kind}")  # an entry that no longer checks is a miss
                    problem = str(exc) if exc.kind == "usage" else f"its answer does not check ({exc})"
                else:
                    self._count(purpose, cache_hits=1, cached_prompt_tokens=prompt_tokens,
                                cached_completion_tokens=completion_tokens)
                    return answer
        self._count(purpose, cache_misses=1)
        if not self.can_call:
            self._fail(purpose, "cache_miss")
            raise self._miss_error(purpose, key, "chat", problem)
        if purpose in self._given_up:
            self._fail(purpose, "gave_up")
            raise LLMError(f"{purpose}: not sent: {self._given_up[purpose]} queries had already failed, more than "
                           f"--llm-max-fallback {self.max_fallback:g} of the {self._horizon[purpose]} this run makes, "
                           "so the run is invalid whatever the endpoint answers now", reason="gave_up")

        state: dict[str, Any] = {}

        def send() -> Any:
            return self._post(lambda: self._sdk().chat.completions.create(**sent))

        def check(resp: Any) -> dict:
            if isinstance(resp, (str, bytes)):  # a body the SDK could not read as a completion (an HTML page)
                text = resp if isinstance(resp, str) else resp.decode("utf-8", "replace")
                raise _BadAnswer("bad_response", f"the endpoint's answer is not a chat completion: {text[:60]!r}")
            usage = getattr(resp, "usage", None)
            pt = int(getattr(usage, "prompt_tokens", 0) or 0)
            ct = int(getattr(usage, "completion_tokens", 0) or 0)
            self._count(purpose, prompt_tokens=pt, completion_tokens=ct)
            choices = getattr(resp, "choices", None) or []
            if not choices:
                raise _BadAnswer("no_choices", "the answer has no choices")
            choice = choices[0]
            message = getattr(choice, "message", None)
            if getattr(message, "refusal", None):
                raise _BadAnswer("refusal", f"the model refused: {message.refusal[:80]!r}")
            if getattr(choice, "finish_reason", None) == "length":
                raise _BadAnswer("truncated", "the answer was cut off (finish_reason=length)")
            content = getattr(message, "content", None)
            answer = check_content(content)
            state.update(content=content, usage={"prompt_tokens": pt, "completion_tokens": ct},
                         served_by=getattr(resp, "model", None))
            return answer

        answer = self._attempts(purpose, send, check)
        if self.cache is not None:
            self.cache.put("chat", key, {
                "kind": "chat", "request": {**request, "sample": int(sample)}, "response": answer,
                "content": state["content"], "usage": state["usage"], "served_by": state["served_by"],
                "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            })
        return answer

    # -- embeddings ----------------------------------------------------------------------
    def embed(self, texts: Sequence[str], model: str = DEFAULT_EMBEDDING_MODEL) -> np.ndarray:
        """Embeddings from the endpoint's ``/embeddings`` (float format), cached per text; ``(n, d)`` float32."""
        texts = [str(t) for t in texts]
        purpose = f"embeddings:{model}"
        if not texts:
            return np.zeros((0, 0), dtype=np.float32)
        keys = [cache_key({"kind": "embed", "model": model, "input": t}) for t in texts]
        vectors: dict[str, list[float]] = {}
        problems: dict[str, str] = {}  # why a cached entry cannot be used
        self._count(purpose, queries=len(texts))
        if self.cache is not None:
            for k in dict.fromkeys(keys):
                entry, why = self.cache.read("embed", k)
                vec = entry.get("response") if entry else None
                if isinstance(vec, list) and vec and all(isinstance(x, (int, float)) for x in vec):
                    vectors[k] = vec
                elif entry is not None:
                    why = "field 'response' is not a non-empty list of numbers"
                if why:
                    problems[k] = why
        hits = sum(1 for k in keys if k in vectors)
        self._count(purpose, cache_hits=hits, cache_misses=len(keys) - hits)
        todo = [(k, t) for k, t in dict(zip(keys, texts)).items() if k not in vectors]
        if todo and not self.can_call:
            self._fail(purpose, "cache_miss")
            k = next((k for k, _ in todo if k in problems), todo[0][0])
            raise self._miss_error(purpose, k, "embed", problems.get(k))
        for start in range(0, len(todo), EMBED_BATCH):
            chunk = todo[start:start + EMBED_BATCH]
            inputs = [t for _, t in chunk]

            def send(inputs=inputs) -> Any:
                return self._post(lambda: self._sdk().embeddings.create(model=model, input=inputs,
                                                                        encoding_format="float"))

            def check(resp: Any, n=len(inputs)) -> list[list[float]]:
                usage = getattr(resp, "usage", None)
                self._count(purpose, prompt_tokens=int(getattr(usage, "prompt_tokens", 0) or 0))
                data = sorted(getattr(resp, "data", None) or [], key=lambda d: getattr(d, "index", 0))
                if len(data) != n:
                    raise _BadAnswer("embedding_count", f"asked for {n} embeddings, got {len(data)}")
                out = [list(getattr(d, "embedding", None) or []) for d in data]
                if not out[0] or any(len(v) != len(out[0]) for v in out):
                    raise _BadAnswer("embedding_shape", "embeddings are empty or of different lengths")
                return out

            for (k, t), vec in zip(chunk, self._attempts(purpose, send, check)):
                vec = [float(x) for x in np.asarray(vec, dtype=np.float32)]
                vectors[k] = vec
                if self.cache is not None:
                    self.cache.put("embed", k, {"kind": "embed", "request": {"model": model, "input": t},
                                                "response": vec})
        dims = {len(vectors[k]) for k in keys}
        if len(dims) != 1:
            raise LLMError(f"{purpose}: cached and new embeddings have different lengths {sorted(dims)}; "
                           "the cache mixes two models under one name")
        return np.asarray([vectors[k] for k in keys], dtype=np.float32)


# -- configuration from settings / environment ----------------------------------------------
SETTING_KEYS = ("model", "base_url", "api_key", "cache_dir", "cache_only", "timeout", "max_retries", "backoff",
                "max_consecutive_failures", "max_failing_seconds", "max_tokens", "max_fallback")


def _max_tokens(value: int | Mapping[str, int] | None) -> dict[str, int]:
    """Caps per purpose: the defaults, overridden by one int for every purpose or a {purpose: int} mapping."""
    caps = dict(DEFAULT_MAX_TOKENS)
    if value is None:
        return caps
    if isinstance(value, Mapping):
        items = dict(value)
    else:
        items = {p: value for p in [*caps, "*"]}
    for purpose, n in items.items():
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise UsageError(f"LLM max_tokens for {purpose!r} must be an integer >= 1, got {n!r}")
        caps[str(purpose)] = n
    return caps


def cached_usage(entry: Mapping[str, Any]) -> tuple[int, int]:
    """``(prompt_tokens, completion_tokens)`` recorded in a cache entry (absent counts are 0); ValueError
    naming the field when they are malformed. The client and ``initiative llm cache`` both read them here."""
    usage = entry.get("usage")
    if usage is None:
        return 0, 0
    if not isinstance(usage, Mapping):
        raise ValueError(f"field 'usage' is not an object: {usage!r:.40}")
    counts = []
    for name in ("prompt_tokens", "completion_tokens"):
        n = usage.get(name)
        if n is None:
            n = 0
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"field 'usage.{name}' is not a token count: {n!r:.40}")
        counts.append(n)
    return counts[0], counts[1]


def _cached_usage(entry: Mapping[str, Any]) -> tuple[int, int]:
    try:
        return cached_usage(entry)
    except ValueError as exc:  # the entry is corrupt: a miss, counted as cache_usage
        raise _BadAnswer("usage", str(exc)) from None


def _env_number(name: str, convert: Callable[[str], Any], what: str, zero: bool = False,
                high: float = float("inf")) -> Any:
    """An optional number > 0 (>= 0 with ``zero``, at most ``high``) from the environment variable ``name``;
    a bad one is a UsageError naming it."""
    value = os.environ.get(name)
    if not value:
        return None
    try:
        n = convert(value)
    except ValueError:
        n = None
    if n is None or not (0 <= n if zero else 0 < n) or not n <= high or n == float("inf"):
        raise UsageError(f"${name}={value!r}: must be {what}")
    return n


def _truthy(value: str | None) -> bool:
    return (value or "").strip().lower() in ("1", "true", "yes", "on")


def default_cache_dir() -> Path:
    from ..data.paths import cache_dir

    return cache_dir() / "llm"


def client_from_settings(settings: Mapping[str, Any] | None = None) -> LLMClient | None:
    """The run's client from settings (command line), then the environment; None when there is nothing to ask.

    Keys (all optional): ``model`` ($INITIATIVE_LLM_MODEL, default gpt-4o-mini), ``base_url``
    ($OPENAI_BASE_URL), ``api_key`` ($OPENAI_API_KEY), ``cache_dir`` ($INITIATIVE_LLM_CACHE;
    with an endpoint and no cache given, the project cache ``~/.cache/initiative/llm``),
    ``cache_only`` ($INITIATIVE_LLM_CACHE_ONLY), ``timeout`` ($INITIATIVE_LLM_TIMEOUT, 60 s),
    ``max_retries`` ($INITIATIVE_LLM_RETRIES, 4), ``backoff`` ($INITIATIVE_LLM_BACKOFF, 1 s, doubled
    per retry), ``max_consecutive_failures`` (5) and ``max_failing_seconds`` (120) for stopping on a
    down endpoint, ``max_fallback`` ($INITIATIVE_LLM_MAX_FALLBACK, 0.01: the share of a role's queries
    that may fall back before the run is invalid). Returns None when there is neither an endpoint
    (a key or a base URL) nor an explicitly given cache to replay.
    """
    s = {k: v for k, v in dict(settings or {}).items() if v is not None}
    unknown = sorted(set(s) - set(SETTING_KEYS))
    if unknown:
        raise UsageError(f"unknown LLM setting(s) {unknown} (known: {', '.join(SETTING_KEYS)})")
    env = os.environ
    model = s.get("model") or env.get(ENV_MODEL) or DEFAULT_MODEL
    base_url = s.get("base_url") or env.get("OPENAI_BASE_URL") or None
    if base_url is not None:
        check_base_url(base_url, "LLM base_url" if s.get("base_url") else "$OPENAI_BASE_URL")
    api_key = s.get("api_key") or env.get("OPENAI_API_KEY") or None
    cache_dir = s.get("cache_dir") or env.get(ENV_CACHE) or None
    cache_only = bool(s.get("cache_only")) or _truthy(env.get(ENV_CACHE_ONLY))
    max_tokens = s.get("max_tokens")
    if max_tokens is None:
        max_tokens = _env_number(ENV_MAX_TOKENS, int, "a whole number of tokens >= 1")
    timeout = s.get("timeout") or _env_number(ENV_TIMEOUT, float, "a number of seconds > 0") or 60.0
    def first(key: str, env_value: Any, default: Any) -> Any:
        return s[key] if key in s else env_value if env_value is not None else default

    try:
        timeout = float(timeout)
        max_retries = int(first("max_retries", _env_number(ENV_RETRIES, int, "a whole number >= 0", zero=True), 4))
        backoff = float(first("backoff", _env_number(ENV_BACKOFF, float, "a number of seconds >= 0", zero=True), 1.0))
        max_fail = int(s.get("max_consecutive_failures", 5))
        max_failing = float(s.get("max_failing_seconds", DEFAULT_MAX_FAILING_SECONDS))
        max_fallback = float(first("max_fallback", _env_number(ENV_MAX_FALLBACK, float, "a share between 0 and 1",
                                                                zero=True, high=1.0), DEFAULT_MAX_FALLBACK))
    except (TypeError, ValueError) as exc:
        raise UsageError(f"bad LLM setting: {exc}") from None
    has_endpoint = bool(base_url or api_key)
    if not has_endpoint and cache_dir is None:
        if cache_only:
            raise UsageError("--llm-cache-only needs a cache directory (--llm-cache DIR or $INITIATIVE_LLM_CACHE)")
        return None
    if cache_dir is None:
        cache_dir = default_cache_dir()
    return LLMClient(model=model, base_url=base_url, api_key=api_key, cache_dir=cache_dir, cache_only=cache_only,
                     timeout=timeout, max_retries=max_retries, backoff=backoff, max_consecutive_failures=max_fail,
                     max_failing_seconds=max_failing, max_tokens=max_tokens, max_fallback=max_fallback)
