// End-to-end tests of the embedding API (docs/embedding.md): the jsPsych
// example study and the plain page with two missions that posts its log.
// Needs `npm ci` in static/embed (jsPsych, pinned) besides the usual set-up.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { writeFileSync } from 'node:fs';
import { createServer } from 'node:http';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { ctx, openPage } from './harness.mjs';

/** `usar replay` of `log` (text): its summary line. */
function replay(log, name) {
  const file = join(tmpdir(), `usar-e2e-${name}-${process.pid}.jsonl`);
  writeFileSync(file, log);
  const r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  return JSON.parse(r.stdout.trim().split('\n').pop());
}

test('jsPsych example: consent, a short mission, the questionnaire; the data holds the summary and a replayable log', async () => {
  const errors = [];
  const page = await openPage('static/embed/jspsych-example.html?speed=400&steps=800&end_ms=0&seed=5', errors);
  await page.locator('button', { hasText: 'I agree' }).click();
  await page.locator('#game').waitFor({ state: 'visible', timeout: 30000 });
  await page.waitForFunction(() => globalThis.jsPsych.data.get().filter({ task: 'mission' }).count() === 1,
    null, { timeout: 300000 });
  await page.locator('#jspsych-survey-likert-next').waitFor({ timeout: 30000 });
  assert.equal(await page.locator('#game').count(), 0, 'the mission was removed before the questionnaire');
  const data = await page.evaluate(() => globalThis.jsPsych.data.get().filter({ task: 'mission' }).values()[0]);
  assert.equal(data.error, undefined);
  const { summary, log, config } = data;
  console.log('jsPsych mission data', JSON.stringify(summary), `log ${log.length} chars`);
  assert.equal(summary.reason, 'completed');
  assert.equal(summary.mission, 'saturn-a');
  assert.equal(summary.seed, 5);
  assert.deepEqual(Object.keys(summary.evacuated).sort(), ['A', 'B', 'C']);
  assert.equal(config.missionSteps, 800);
  assert.equal(summary.logLines, log.trim().split('\n').length);
  const r = replay(log, 'jspsych');
  assert.equal(r.ok, true);
  assert.equal(r.score, summary.score);
  assert.equal(r.steps, summary.steps);
  // The questionnaire, then the end of the study.
  await page.locator('input[name="Q0"]').nth(3).check();
  await page.locator('input[name="Q1"]').nth(2).check();
  await page.locator('#jspsych-survey-likert-next').click();
  await page.waitForFunction(() => document.body.dataset.finished === 'true', null, { timeout: 10000 });
  const answers = await page.evaluate(() => globalThis.jsPsych.data.get().filter({ task: 'questionnaire' }).values()[0].response);
  assert.deepEqual(answers, { teammates: 3, advisor: 2 });
  assert.deepEqual(errors, []);
  await page.close();
});

test('plain page: practice then test, the log posted with retries and the participant told after the server confirmed', async () => {
  // The researcher's server: refuses the first post (503), keeps the second.
  const posts = [];
  const server = createServer((req, res) => {
    let body = '';
    req.on('data', (d) => { body += d; });
    req.on('end', () => {
      posts.push(body);
      res.writeHead(posts.length === 1 ? 503 : 200, { 'Access-Control-Allow-Origin': '*' });
      res.end(posts.length === 1 ? 'busy' : 'ok');
    });
  });
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  const url = `http://127.0.0.1:${server.address().port}/results`;
  try {
    const errors = [];
    const page = await openPage(`static/embed/two-missions.html?speed=400&practice=500&test=800&seed=3&post=${encodeURIComponent(url)}`, errors);
    await page.locator('#next', { hasText: 'Start the practice' }).click();
    await page.locator('#next', { hasText: 'Start the test' }).waitFor({ timeout: 300000 });
    assert.equal(await page.locator('#game').count(), 0, 'the practice mission was removed');
    await page.locator('#next').click();
    await page.waitForFunction(() => document.body.dataset.saved, null, { timeout: 300000 });
    assert.equal(await page.evaluate(() => document.body.dataset.saved), '2', 'saved on the second attempt');
    assert.match(await page.locator('#title').textContent(), /Thank you/);
    assert.equal(posts.length, 2);
    assert.equal(posts[0], posts[1], 'the retry sent the same log');
    const score = Number(await page.evaluate(() => document.body.dataset.testScore));
    const r = replay(posts[1], 'two-missions');
    assert.equal(r.ok, true);
    assert.equal(r.score, score);
    assert.match(posts[1], /saturn-a/, 'the test mission\'s log, not the practice\'s');
    assert.deepEqual(errors.filter((e) => !/503/.test(e)), []);
    await page.close();
  } finally {
    server.close();
  }
});
