"""A Grid2Op agent backed by a running grid-agent server (POST /act)."""
from .agent import GridAgentClient, ServerError

__all__ = ["GridAgentClient", "ServerError"]
