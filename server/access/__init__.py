"""Who may reach the service and what they did: the gate (loopback, origin, body limits), named access tokens,
the audit log and the ``tankside token`` command (docs/service.md)."""
