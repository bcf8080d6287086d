#!/usr/bin/env bash
# Print the path of a working Python 3.10 interpreter (ROS 2 Humble's Python), or exit 1 when there is none.
# Candidates: python3.10 on PATH (a pyenv shim that is not active fails the check), then pyenv's installs.
set -u
candidates=(python3.10)
root=$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")
for p in "$root"/versions/3.10*/bin/python3.10 /usr/bin/python3.10 /usr/local/bin/python3.10; do
  candidates+=("$p")
done
for py in "${candidates[@]}"; do
  if "$py" -c 'import sys, venv; sys.exit(sys.version_info[:2] != (3, 10))' >/dev/null 2>&1; then
    command -v "$py" 2>/dev/null || echo "$py"
    exit 0
  fi
done
exit 1
