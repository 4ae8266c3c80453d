// The dashboard (web/dashboard/, docs/api.md "Dashboard"), compiled into the binary so
// that no install path is needed: the page at "/", its JavaScript bundle (three.js,
// uPlot and the page's own modules, bundled by esbuild at build time) at /dashboard.js
// and its style sheet at /dashboard.css. Defined in dashboard_assets.cpp, which
// web/embed_assets.cmake generates from the bundle.
#pragma once

#include <string_view>

namespace regait::web {

std::string_view dashboard_html();
std::string_view dashboard_js();
std::string_view dashboard_css();
// A hash of the three, for ETag: changes with every change of the page.
std::string_view dashboard_tag();

}  // namespace regait::web
