"""Debian's headless Chromium for the tests that render the project's HTML (CI installs it)."""

import os
import shutil
import subprocess

import pytest


def chromium() -> str:
    """The browser's path; skips the test where it is missing, except on CI."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("CI"):
            raise AssertionError("CI must install Debian's chromium (see .ci/run)")
        pytest.skip("chromium is not installed here (apt-get install chromium)")
    return browser


def flags(profile) -> list[str]:
    """Headless, offline, a fresh profile: the flags this machine's closed network needs."""
    return ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={profile}"]


def print_pdf(html, pdf, profile) -> None:
    """Print the page to PDF as a browser's print dialog would (no header or footer)."""
    r = subprocess.run([chromium(), *flags(profile), "--no-pdf-header-footer", f"--print-to-pdf={pdf}",
                        html.as_uri()], capture_output=True, text=True, timeout=180)
    assert pdf.is_file() and pdf.stat().st_size > 0, r.stderr[-2000:]


def webdriver(profile, extra=()):
    """Selenium driving Debian's headless Chromium through its chromium-driver (CI installs
    both); skips where they are missing, except on CI. ``extra``: more browser flags."""
    from selenium import webdriver as wd
    from selenium.webdriver.chrome.service import Service

    browser = chromium()
    driver = shutil.which("chromedriver")
    if driver is None:
        if os.environ.get("CI"):
            raise AssertionError("CI must install Debian's chromium-driver (see .ci/run)")
        pytest.skip("chromedriver is not installed here (apt-get install chromium-driver)")
    opts = wd.ChromeOptions()
    opts.binary_location = browser
    for f in flags(profile) + ["--window-size=1400,1100", *extra]:
        opts.add_argument(f.replace("--headless", "--headless=new"))
    return wd.Chrome(options=opts, service=Service(executable_path=driver))
