// The screenshot in docs/debugging.md: a real VS Code session (code-server
// 4.99.4, VS Code 1.99.3) in headless Chromium, driven by puppeteer-core.
//
// Set-up, once (Node 20; nothing here is fetched by CI):
//   npm install --ignore-scripts code-server@4.99.4, then in its
//   lib/vscode: `npm install --omit=dev --ignore-scripts`, node-gyp rebuild
//   of its native modules (node-pty, @vscode/spdlog, kerberos,
//   @parcel/watcher, native-watchdog) and of argon2, the system `rg` as
//   @vscode/ripgrep/bin/rg; `apt-get install chromium`;
//   `npm install puppeteer-core@23`.
//   The workspace: examples/elder_assistant.rpl and .toml, and a
//   .vscode/launch.json of one configuration,
//   { "type": "rpl", "request": "launch", "program":
//     "${workspaceFolder}/elder_assistant.rpl", "at": 1081001 };
//   editors/vscode (after `npm ci --omit=dev`) as the extension
//   `rpl.rpl-0.1.0`, with "rpl.debug.path" set to this build's `rpl`.
//   Then: code-server --auth none --bind-addr 127.0.0.1:8080 WORKSPACE
//
// Run: node scripts/debug_screenshot.js docs/debugging.png F11,F11,F10,F11
// It opens the program, presses F5 (the session starts at tick 1081001),
// steps into the detector's `fire`, the two rules and the `join` into
// $BatteryCharging, expands the globals and sensors, evaluates two
// expressions in the Debug Console, and takes the screenshot.
const puppeteer = require("puppeteer-core");
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
(async () => {
  const browser = await puppeteer.launch({
    executablePath: "/usr/bin/chromium",
    headless: true,
    args: ["--no-sandbox", "--window-size=1600,1000"],
    defaultViewport: { width: 1600, height: 1000 },
  });
  const page = await browser.newPage();
  await page.goto("http://127.0.0.1:8080/", { waitUntil: "networkidle2", timeout: 60000 });
  await page.waitForSelector(".monaco-workbench", { timeout: 60000 });
  await sleep(6000);
  await page.keyboard.down("Control"); await page.keyboard.press("KeyP"); await page.keyboard.up("Control");
  await sleep(1500);
  await page.keyboard.type("elder_assistant.rpl");
  await sleep(1500);
  await page.keyboard.press("Enter");
  await sleep(4000);
  await page.keyboard.press("F5");
  await sleep(8000);
  for (const k of (process.argv[3] || "F11").split(",")) {
    await page.keyboard.press(k);
    await sleep(3500);
  }
  // Expand the sensors and the globals, and ask the console.
  for (const scope of ["Sensors", "Globals"]) {
    try {
      await page.locator(`.debug-view-content ::-p-text(${scope})`).setTimeout(3000).click();
      await sleep(1200);
    } catch (e) { console.error("no scope", scope, e.message); }
  }
  try {
    await page.locator(".repl-input-wrapper").setTimeout(3000).click();
    await sleep(500);
    await page.keyboard.type("battery < 0.2");
    await page.keyboard.press("Enter");
    await sleep(1500);
    await page.keyboard.type("ROUND[1].y");
    await page.keyboard.press("Enter");
    await sleep(1500);
  } catch (e) { console.error("no console", e.message); }
  await page.screenshot({ path: process.argv[2] });
  await browser.close();
})().catch((e) => { console.error(e); process.exit(1); });
