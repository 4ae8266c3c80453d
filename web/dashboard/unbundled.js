// Served as /dashboard.js by a build configured with REGAIT_DASHBOARD_BUNDLE=OFF (no node
// at build time; web/CMakeLists.txt): the page says so, the API works as documented.
"use strict";
document.querySelector("main").textContent =
  "This regait binary was built without the dashboard's bundle (REGAIT_DASHBOARD_BUNDLE=OFF). " +
  "The API is there: /api/status, /api/stream, /metrics (docs/api.md).";
