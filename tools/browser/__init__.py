"""The browser test tier: HTML pages checked as rendered by headless Chromium (``make test-browser``)."""
