"""A Grid2Op agent backed by a running grid-agent server (POST /act)."""
from .agent import GridAgentClient
from .http import Connection, ServerError

__all__ = ["Connection", "GridAgentClient", "ServerError"]
