#!/usr/bin/python3
"""The viewer in a real browser (Debian's chromium, chromium-driver and python3-selenium).

Starts `tilf serve` on a small studio capture made here, opens the page headless and checks,
as a user would see it: a frame appears and refines; moving a light with the editor changes
the frame and adds an event to the timeline; scrubbing back shows the old frame again; a light
is added and removed; a slice is picked on the top view; the console stays free of errors.
Screenshots go to --out.
"""
import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait


def run(*args):
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL)


def make_capture(tilf, root, out):
    scene = os.path.join(root, 'deploy/scenes/studio/scene.json')
    probes = os.path.join(out, 'probes')
    ilf = os.path.join(out, 'studio.tilf')
    run(tilf, 'capture', 'synth', '--scene', scene, '--grid', '2x2x2', '--res', '32x16',
        '--spp', '8', '--out', probes)
    run(tilf, 'ilf', 'build', '--probes', os.path.join(probes, 'probes.json'), '--scene', scene,
        '--out', ilf, '--representation', 'table', '--face-res', '8', '--dir-res', '8')
    return scene, ilf


class Serve:
    """`tilf serve` on a free loopback port; its address read from its first line."""

    def __init__(self, tilf, root, scene, ilf, out):
        objects = os.path.join(root, 'deploy/scenes/studio/objects.json')
        db = os.path.join(out, 'timeline.sqlite')
        if os.path.exists(db):
            os.remove(db)
        self.log = open(os.path.join(out, 'serve.log'), 'w')
        self.proc = subprocess.Popen(
            [tilf, 'serve', '--ilf', ilf, '--scene', scene, '--objects', objects, '--db', db,
             '--bind', '127.0.0.1:0', '--upoints', '256', '--max-spp', '16'],
            stdout=subprocess.PIPE, stderr=self.log, text=True)
        line = self.proc.stdout.readline()
        match = re.search(r'http://([0-9.]+:[0-9]+)/v1', line)
        if not match:
            raise RuntimeError('tilf serve did not start: ' + line)
        self.url = 'http://' + match.group(1)

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=30)
        self.log.close()


def browser():
    options = webdriver.ChromeOptions()
    options.binary_location = '/usr/bin/chromium'
    for flag in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
                 '--window-size=1400,1000', '--disable-extensions', '--no-first-run'):
        options.add_argument(flag)
    options.set_capability('goog:loggingPrefs', {'browser': 'ALL'})
    return webdriver.Chrome(service=Service('/usr/bin/chromedriver'), options=options)


# The shown frame's pixels summed per channel, read back through a canvas.
FRAME_SUM = """
const img = document.getElementById('frame');
if (!img.complete || !img.naturalWidth) return null;
const c = document.createElement('canvas');
c.width = img.naturalWidth; c.height = img.naturalHeight;
const g = c.getContext('2d');
g.drawImage(img, 0, 0);
const d = g.getImageData(0, 0, c.width, c.height).data;
let r = 0, gr = 0, b = 0;
for (let i = 0; i < d.length; i += 4) { r += d[i]; gr += d[i + 1]; b += d[i + 2]; }
return [r, gr, b, img.dataset.version, Number(img.dataset.samples)];
"""


class Page:
    def __init__(self, driver, out):
        self.driver = driver
        self.out = out
        self.wait = WebDriverWait(driver, 60, poll_frequency=0.1)

    def shot(self, name):
        self.driver.save_screenshot(os.path.join(self.out, name + '.png'))

    def frame(self):
        return self.driver.execute_script(FRAME_SUM)

    def refined(self, version, spp):
        """Waits for the frame of version refined to spp samples; returns its sums."""
        def done(_):
            f = self.frame()
            return f if f and f[3] == str(version) and f[4] == spp else None
        return self.wait.until(done)

    def events(self):
        return int(self.driver.find_element(By.ID, 'events').get_attribute('data-count') or 0)

    def light(self, light_id):
        found = self.driver.find_elements(By.CSS_SELECTOR, f'.light[data-id="{light_id}"]')
        return found[0] if found else None

    def set_value(self, element, value):
        self.driver.execute_script(
            'arguments[0].value = arguments[1];'
            'arguments[0].dispatchEvent(new Event("input", {bubbles: true}));'
            'arguments[0].dispatchEvent(new Event("change", {bubbles: true}));',
            element, value)


def api(base, path):
    with urllib.request.urlopen(base + path, timeout=30) as r:
        return json.load(r)


def check(condition, message):
    if not condition:
        raise AssertionError(message)


def scenario(page, base):
    d = page.driver
    d.get(base + '/')
    page.wait.until(lambda _: d.find_element(By.TAG_NAME, 'body').get_attribute('data-ready'))
    page.set_value(d.find_element(By.ID, 'spp'), '8')

    # A frame appears and refines.
    first = page.wait.until(lambda _: page.frame())
    check(first[4] >= 1, 'a first frame')
    before = page.refined(0, 8)
    check(sum(before[:3]) > 0, 'the frame is not black')
    page.shot('1-capture')

    # Moving a light with the editor: a new event, and the frame changes.
    events = page.events()
    # The light models SLF found in this small capture: the two ceiling panels.
    panel = page.light('panel1')
    check(panel is not None, 'panel1 is listed')
    page.set_value(panel.find_element(By.CSS_SELECTOR, 'input.intensity'), '0.1')
    panel.find_element(By.CSS_SELECTOR, 'button.apply').click()
    page.wait.until(lambda _: page.events() == events + 1)
    dimmed = page.refined(1, 8)
    check(sum(dimmed[:3]) < 0.98 * sum(before[:3]), f'dimming a panel darkens the frame: '
          f'{sum(dimmed[:3])} vs {sum(before[:3])}')
    check(api(base, '/v1/lights/panel1')['light']['intensity'] < 0.2, 'the change is stored')
    page.shot('2-panel-dimmed')

    # Scrubbing back to the capture shows the old frame again.
    page.set_value(d.find_element(By.ID, 'scrub'), '0')
    again = page.refined(0, 8)
    check(again[:3] == before[:3], f'the capture frame again: {again} vs {before}')
    page.shot('3-scrubbed-back')
    live = d.find_element(By.ID, 'live')
    live.click()
    page.refined(1, 8)

    # A light added with the form, then removed with its button.
    events = page.events()
    d.find_element(By.CSS_SELECTOR, '#lights + details > summary').click()
    d.find_element(By.ID, 'add-light').click()
    page.wait.until(lambda _: page.light('lamp-1') is not None)
    check(page.events() == events + 1, 'the add is an event')
    lit = page.refined(2, 8)
    check(sum(lit[:3]) > sum(dimmed[:3]), 'the added lamp brightens the frame')
    page.shot('4-lamp-added')
    page.light('lamp-1').find_element(By.CSS_SELECTOR, 'button.remove').click()
    page.wait.until(lambda _: page.light('lamp-1') is None)
    check(page.events() == events + 2, 'the remove is an event')
    removed = page.refined(3, 8)
    check(abs(sum(removed[:3]) - sum(dimmed[:3])) < 0.01 * sum(dimmed[:3]),
          'without the lamp the frame is the dimmed one again')
    page.shot('5-lamp-removed')

    # The slice view: a point picked on the top view.
    top = d.find_element(By.ID, 'top-view')
    webdriver.ActionChains(d).move_to_element(top).click().perform()
    page.wait.until(lambda _: 'version' in d.find_element(By.ID, 'slice-info').text)
    page.shot('6-slice')
    check(d.find_element(By.ID, 'error').text == '', 'no error shown: ' +
          d.find_element(By.ID, 'error').text)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--tilf', required=True)
    parser.add_argument('--root', required=True)
    parser.add_argument('--out', required=True)
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    t0 = time.time()
    scene, ilf = make_capture(args.tilf, args.root, args.out)
    serve = Serve(args.tilf, args.root, scene, ilf, args.out)
    driver = browser()
    try:
        page = Page(driver, args.out)
        try:
            scenario(page, serve.url)
        except Exception:
            page.shot('failure')
            raise
        errors = [e for e in driver.get_log('browser') if e['level'] == 'SEVERE']
        check(not errors, 'console errors: ' + json.dumps(errors, indent=1))
    finally:
        driver.quit()
        serve.stop()
    print(f'viewer browser test passed in {time.time() - t0:.1f} s; screenshots in {args.out}')


if __name__ == '__main__':
    try:
        main()
    except AssertionError as e:
        print('FAILED:', e, file=sys.stderr)
        sys.exit(1)
