// Drives headless Chromium (playwright-core, Debian's /usr/bin/chromium) against a `ggflow view`
// page and prints what it saw as one JSON line; tests/view.rs judges it.
//   node check_page.mjs URL OUT_DIR file|live
// It saves the screenshots it compares in OUT_DIR.
import { chromium } from 'playwright-core';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';

const [url, outDir, mode = 'file'] = process.argv.slice(2);
const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
// Flags for a root, sandboxed, offline machine; SwiftShader gives WebGL without a GPU.
const browser = await chromium.launch({
  executablePath,
  args: [
    '--no-sandbox',
    '--disable-gpu',
    '--use-angle=swiftshader',
    '--enable-unsafe-swiftshader',
    '--disable-quic',
    '--no-first-run',
    '--disable-background-networking',
    '--disable-component-update',
    '--disable-sync',
    '--autoplay-policy=no-user-gesture-required',
  ],
});
const result = { console_errors: [], mode };
try {
  const page = await browser.newPage({ viewport: { width: 1000, height: 720 } });
  page.on('console', (m) => {
    if (m.type() === 'error') result.console_errors.push(m.text());
  });
  page.on('pageerror', (e) => result.console_errors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => document.body.dataset.ready === 'true', null, { timeout: 30000 });

  // Pixels of the 3-D canvas: how many are the figure's (light) colour, and how many differ from
  // the previous grab (kept in the page: moving 1.5 MB of pixels out would take longer than 1 s).
  const grab = () =>
    page.evaluate(() => {
      const src = document.getElementById('scene');
      const c = document.createElement('canvas');
      c.width = src.width;
      c.height = src.height;
      const ctx = c.getContext('2d');
      ctx.drawImage(src, 0, 0);
      const d = ctx.getImageData(0, 0, c.width, c.height).data;
      let body = 0;
      let changed = 0;
      const prev = window.__previousGrab;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i] > 150 && d[i + 1] > 150 && d[i + 2] > 150) body++;
        if (prev && Math.abs(d[i] - prev[i]) + Math.abs(d[i + 1] - prev[i + 1]) + Math.abs(d[i + 2] - prev[i + 2]) > 24) changed++;
      }
      window.__previousGrab = d;
      return { width: c.width, height: c.height, body, changed, time: document.getElementById('clock').textContent };
    });

  if (mode === 'live') {
    await page.waitForFunction(() => Number(document.body.dataset.poses || 0) > 5, null, { timeout: 30000 });
  } else {
    await page.click('#play');
    await page.waitForTimeout(400);
  }
  const first = await grab();
  const posesBefore = await page.evaluate(() => Number(document.body.dataset.poses || 0));
  writeFileSync(join(outDir, `${mode}-1.png`), await page.screenshot());
  await page.waitForTimeout(1000);
  const second = await grab();
  const posesAfter = await page.evaluate(() => Number(document.body.dataset.poses || 0));
  writeFileSync(join(outDir, `${mode}-2.png`), await page.screenshot());
  result.canvas = [first.width, first.height];
  result.body_pixels = first.body;
  result.changed_pixels = second.changed;
  result.clock_at_grabs = [first.time, second.time];
  result.poses = [posesBefore, posesAfter];
  result.lane_gestures = await page.evaluate(() => document.querySelectorAll('#lane .gesture').length);
  result.clock = await page.evaluate(() => document.getElementById('clock').textContent);
  result.status = await page.evaluate(() => document.getElementById('status').textContent);
  if (mode === 'file') {
    // Hover the first gesture: its tooltip shows predicted against matched parameters.
    const g = page.locator('#lane .gesture').first();
    if ((await g.count()) > 0) {
      await g.hover({ force: true });
      result.tooltip = await page.evaluate(() => document.getElementById('tooltip').textContent);
    }
  }
} catch (e) {
  result.failure = String(e && e.stack ? e.stack : e);
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
