"""The viewer tier's browser and sites: Debian's Chromium through Playwright, and each Lichtblick
build served with the rig's layout (aofc_rig.viewer_apps). Without the builds or the browser the tier
fails with one line that says where to get them."""
import pytest
import viewers


@pytest.fixture(scope="session")
def sites():
    """{Viewer: its Site}, every build unpacked and served for the session."""
    missing = viewers.missing_builds()
    if missing:
        pytest.fail(missing, pytrace=False)
    served = {viewer: viewers.Site(viewers.unpacked(viewer)) for viewer in viewers.VIEWERS}
    yield served
    for site in served.values():
        site.close()


@pytest.fixture(scope="session")
def browser():
    """Chromium, headless; closed (with Playwright's driver) after the session, pass or fail."""
    if viewers.chromium() is None:
        pytest.fail(viewers.MISSING_BROWSER, pytrace=False)
    with viewers.browser() as launched:
        yield launched


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failed test leaves a picture of every open tab, named in its report."""
    outcome = yield
    report = outcome.get_result()
    browser = item.funcargs.get("browser") if hasattr(item, "funcargs") else None
    if report.failed and browser is not None and browser.is_connected():
        folder = item.config._tmp_path_factory.mktemp("viewer-failure")  # noqa: SLF001 (pytest's own factory)
        pages = [page for context in browser.contexts for page in context.pages]
        shots = [viewers.screenshot(page, folder / f"tab{n}.png") for n, page in enumerate(pages)]
        report.sections.append(("viewer tabs", "\n".join(str(s) for s in shots if s)))
