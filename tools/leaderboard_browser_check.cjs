// Check leaderboard.html in headless Chromium: the filters, a sort, an overview cell's link
// and a record link; then screenshot the overview. Not part of the test suite (CI has no
// browser); the suite checks the page's structure with a parser (tests/test_html.py).
//
//   apt-get install -y chromium && (cd /tmp/pw && npm install playwright-core)
//   dadbench leaderboard --runs results/runs --out /tmp/lb
//   NODE_PATH=/tmp/pw/node_modules node tools/leaderboard_browser_check.cjs \
//       /tmp/lb/leaderboard.html /tmp/lb/overview.png
//
// Prints one line per check and exits 1 if any fails. docs/leaderboard-page.md describes it.
const path = require("path");
const os = require("os");
const fs = require("fs");
const { chromium } = require("playwright-core");

const FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync"];

async function main() {
  const page_path = path.resolve(process.argv[2] || "results/leaderboard.html");
  const shot = process.argv[3];
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "dadbench-chromium-"));
  const ctx = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium", headless: true, args: FLAGS,
    viewport: { width: 1400, height: 1000 } });
  const page = ctx.pages()[0] || await ctx.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  const results = [];
  const check = (name, ok, detail) => {
    results.push(ok);
    console.log(`${ok ? "ok  " : "FAIL"} ${name}${detail ? ": " + detail : ""}`);
  };
  await page.goto("file://" + page_path);

  // 1. filters: one task, then one learner
  const tasks = await page.$$eval('select[name="task"] option', (o) => o.map((x) => x.value));
  const task = tasks.includes("pendulum-v0") ? "pendulum-v0" : tasks[1];
  await page.selectOption('select[name="task"]', task);
  const shown = await page.evaluate((t) => {
    const vis = (el) => !el.hidden && el.offsetParent !== null;
    const cols = [...document.querySelectorAll("table.matrix th[data-task]")].filter(vis)
      .map((th) => th.getAttribute("data-task"));
    const rows = [...document.querySelectorAll("tbody tr[data-task]")].filter(vis)
      .map((tr) => tr.getAttribute("data-task"));
    const secs = [...document.querySelectorAll(".sec[data-task]")].filter(vis)
      .map((s) => s.getAttribute("data-task"));
    return { cols, rows, secs };
  }, task);
  check(`filter task=${task}: overview columns`, shown.cols.length > 0 &&
    shown.cols.every((c) => c === task), shown.cols.join(","));
  check(`filter task=${task}: table rows and sections`, shown.rows.length > 0 &&
    shown.rows.every((c) => c === task) && shown.secs.every((c) => c === task),
    `${shown.rows.length} rows, ${shown.secs.length} sections`);
  await page.selectOption('select[name="learner"]', "dad");
  const learners = await page.$$eval("tbody tr[data-learner]", (trs) => trs
    .filter((tr) => !tr.hidden && tr.offsetParent !== null)
    .map((tr) => tr.getAttribute("data-learner")));
  check("filter learner=dad", learners.length > 0 && learners.every((l) => l === "dad"),
    `${learners.length} rows`);
  await page.click("#clear");
  const all = await page.$$eval("tbody tr", (trs) => trs.filter((tr) => tr.hidden).length);
  check("clear shows every row again", all === 0, `${all} hidden`);

  // 2. sort: the test-error column of the task's detailed table, up then down
  const table = page.locator(`.sec[data-task="${task}"] table`).first();
  const head = table.locator("th", { hasText: /^(test error %|shifted %)$/ }).first();
  const column = async () => table.evaluate((t, name) => {
    const i = [...t.tHead.rows[0].cells].findIndex((c) => c.textContent === name);
    return [...t.tBodies[0].rows].map((r) => parseFloat(r.cells[i].getAttribute("data-v")));
  }, await head.textContent());
  await head.click();
  const up = await column();
  await head.click();
  const down = await column();
  const sorted = (a, s) => a.every((v, i) => i === 0 || s * (v - a[i - 1]) >= 0);
  check("sort by error, ascending then descending", up.length > 1 && sorted(up, 1) &&
    sorted(down, -1), up.map((v) => v.toFixed(2)).join(" "));

  // 3. an overview cell links to its entry's line in the details
  const cell = page.locator("table.matrix td a").first();
  const target = await cell.getAttribute("href");
  await cell.click();
  const landed = await page.evaluate((h) => location.hash === h &&
    !!document.getElementById(h.slice(1)), target);
  check("overview cell links to its entry", landed, target);

  // 4. a record link opens the run record
  const rec = page.locator(`.sec[data-task="${task}"] .seeds a`).first();
  const href = await rec.getAttribute("href");
  const seed = parseInt((await rec.textContent()).split(":")[0], 10);
  const resp = await page.goto(new URL(href, "file://" + page_path).href);
  let body = {};
  try { body = JSON.parse(await page.evaluate(() => document.body.innerText)); } catch (e) { }
  check("record link opens its JSON", !!resp && body.config && body.config.task_id === task &&
    body.config.seed === seed, href);
  check("no script errors", errors.length === 0, errors.join("; "));

  // 5. the overview screenshot: from the top of the page to the last domain matrix
  if (shot) {
    await page.goto("file://" + page_path);
    const bottom = await page.evaluate(() => {
      const m = [...document.querySelectorAll("table.matrix")].pop();
      return Math.ceil(m.getBoundingClientRect().bottom + window.scrollY + 16);
    });
    await page.screenshot({ path: shot, clip: { x: 0, y: 0, width: 1400, height: bottom },
      fullPage: true });
    console.log(`wrote ${shot}`);
  }
  await ctx.close();
  fs.rmSync(profile, { recursive: true, force: true });
  process.exit(results.every(Boolean) ? 0 : 1);
}

main().catch((e) => { console.error(e); process.exit(1); });
