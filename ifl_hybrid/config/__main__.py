"""``python -m ifl_hybrid.config``: print docs/settings.md (the settings reference, from the declarations)."""

from ifl_hybrid.config import settings_markdown

print(settings_markdown())
