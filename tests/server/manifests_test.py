#!/usr/bin/python3
"""deploy/kubernetes/ and deploy/container/ checked without a cluster (Debian's python3-yaml).

Every manifest parses; every reference resolves: volumes to the PersistentVolumeClaims,
Secrets and keys defined beside them (the scene ConfigMap to the files of the
`kubectl create configmap` command in docs/deploy.md), selectors to pod labels, Service ports
and probes to container ports, the autoscaler to its Deployment; the probes' paths are routes of
the service (`tilf api openapi`); every `tilf serve` option the Deployment passes is one
`tilf serve --help` lists, and the files it names lie in mounted volumes. The Containerfile
builds on Debian 12 with the repository's own scripts.
"""
import argparse
import os
import re
import shlex
import subprocess
import sys
import json

import yaml

FAILURES = []


def check(condition, message):
    if not condition:
        FAILURES.append(message)


def load(root):
    docs = {}
    folder = os.path.join(root, 'deploy/kubernetes')
    for name in sorted(os.listdir(folder)):
        if not name.endswith('.yaml'):
            continue
        for doc in yaml.safe_load_all(open(os.path.join(folder, name))):
            check(all(k in doc for k in ('apiVersion', 'kind', 'metadata')), f'{name}: {doc}')
            docs[(doc['kind'], doc['metadata']['name'])] = doc
    return docs


def documented_configmaps(root):
    """ConfigMaps docs/deploy.md creates with kubectl: name -> keys (file basenames)."""
    text = open(os.path.join(root, 'docs/deploy.md')).read().replace('\\\n', ' ')
    out = {}
    for line in re.findall(r'kubectl create configmap [^\n`]+', text):
        words = shlex.split(line)
        files = [w.split('=', 1)[1] for w in words if w.startswith('--from-file=')]
        for f in files:
            check(os.path.isfile(os.path.join(root, f)), f'docs/deploy.md: {f} does not exist')
        out[words[3]] = {os.path.basename(f) for f in files}
    return out


def secret_keys(doc):
    return set(doc.get('stringData', {})) | set(doc.get('data', {}))


def check_workload(docs, configmaps, kind, name, doc):
    spec = doc['spec']
    pod = spec['template']
    where = f'{kind}/{name}'
    labels = pod['metadata'].get('labels', {})
    check(spec['selector']['matchLabels'].items() <= labels.items(), f'{where}: selector')
    volumes = {v['name']: v for v in pod['spec'].get('volumes', [])}
    for claim in spec.get('volumeClaimTemplates', []):  # a StatefulSet's own volumes
        volumes[claim['metadata']['name']] = {'persistentVolumeClaim': None}
    for v in volumes.values():
        if v.get('persistentVolumeClaim'):
            claim = v['persistentVolumeClaim']['claimName']
            check(('PersistentVolumeClaim', claim) in docs, f'{where}: no claim {claim}')
        if 'secret' in v:
            secret = docs.get(('Secret', v['secret']['secretName']))
            check(secret is not None, f'{where}: no secret {v["secret"]["secretName"]}')
            for item in v['secret'].get('items', []):
                check(secret and item['key'] in secret_keys(secret), f'{where}: key {item}')
        if 'configMap' in v:
            cm = v['configMap']['name']
            keys = configmaps.get(cm)
            check(keys is not None, f'{where}: no ConfigMap {cm} (manifest or docs/deploy.md)')
            for item in v['configMap'].get('items', []):
                check(keys is not None and item['key'] in keys, f'{where}: {cm} has no {item}')
    mounts = {}
    for c in pod['spec']['containers']:
        ports = {p.get('name'): p['containerPort'] for p in c.get('ports', [])}
        for m in c.get('volumeMounts', []):
            check(m['name'] in volumes, f'{where}: mount of no volume {m["name"]}')
            mounts[m['mountPath']] = volumes.get(m['name'], {})
        for e in c.get('env', []):
            ref = e.get('valueFrom', {}).get('secretKeyRef')
            if ref:
                secret = docs.get(('Secret', ref['name']))
                check(secret and ref['key'] in secret_keys(secret), f'{where}: env {e["name"]}')
        for probe in ('readinessProbe', 'livenessProbe'):
            port = c.get(probe, {}).get('httpGet', {}).get('port')
            if port is not None:
                check(port in ports or port in ports.values(), f'{where}: {probe} port {port}')
    return labels, pod['spec']['containers'], mounts


def mounted_file(mounts, path):
    """Whether path lies in a mounted volume (a ConfigMap's or Secret's as one of its items)."""
    for at, volume in mounts.items():
        if not path.startswith(at.rstrip('/') + '/'):
            continue
        rest = path[len(at.rstrip('/')) + 1:]
        source = volume.get('configMap') or volume.get('secret') or {}
        items = source.get('items')
        return items is None or any(i['path'] == rest for i in items)
    return False


def check_tilf(tilf, container, mounts):
    args = container['args']
    check(args[0] == 'serve', 'the tilf container runs tilf serve')
    help_text = subprocess.run([tilf, 'serve', '--help'], capture_output=True, text=True).stdout
    known = set(re.findall(r'^\s+(--[a-z-]+)', help_text, re.M))
    for a in args[1:]:
        option = a.split('=', 1)[0]
        check(option in known, f'tilf serve has no option {option}')
        if option in ('--ilf', '--scene', '--objects', '--token-file'):
            check(mounted_file(mounts, a.split('=', 1)[1]), f'{a}: not in a mounted volume')
    paths = json.loads(subprocess.run([tilf, 'api', 'openapi'], capture_output=True,
                                      text=True).stdout)['paths']
    for probe in ('readinessProbe', 'livenessProbe'):
        path = container[probe]['httpGet']['path']
        check(path in paths and 'get' in paths[path], f'{probe}: {path} is no route')


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--tilf', required=True)
    parser.add_argument('--root', required=True)
    args = parser.parse_args()
    docs = load(args.root)
    configmaps = documented_configmaps(args.root)
    configmaps.update({n: set(d.get('data', {})) for (k, n), d in docs.items() if k == 'ConfigMap'})
    pods = {}
    for (kind, name), doc in docs.items():
        if kind in ('Deployment', 'StatefulSet'):
            pods[(kind, name)] = check_workload(docs, configmaps, kind, name, doc)
    check(('Deployment', 'tilf') in pods, 'a Deployment named tilf')
    labels, containers, mounts = pods[('Deployment', 'tilf')]
    check_tilf(args.tilf, next(c for c in containers if c['name'] == 'tilf'), mounts)
    for (kind, name), doc in docs.items():
        if kind == 'Service':
            targets = [p for p in pods.values() if doc['spec']['selector'].items() <= p[0].items()]
            check(targets, f'Service/{name}: selects no pods')
            for port in doc['spec']['ports']:
                names = {p.get('name') for t in targets for c in t[1] for p in c.get('ports', [])}
                check(port['targetPort'] in names, f'Service/{name}: port {port["targetPort"]}')
        if kind == 'HorizontalPodAutoscaler':
            ref = doc['spec']['scaleTargetRef']
            check((ref['kind'], ref['name']) in pods, f'HPA/{name}: no {ref}')
    containerfile = open(os.path.join(args.root, 'deploy/container/Containerfile')).read()
    check(re.search(r'^FROM debian:12\b', containerfile, re.M), 'Containerfile: FROM debian:12')
    for script in re.findall(r'/opt/tilf/src/(deploy/\S+\.sh)', containerfile):
        check(os.path.isfile(os.path.join(args.root, script)), f'Containerfile: no {script}')
    if FAILURES:
        print('FAILED:\n  ' + '\n  '.join(FAILURES), file=sys.stderr)
        sys.exit(1)
    print(f'{len(docs)} manifests, {len(pods)} workloads: every reference resolves')


if __name__ == '__main__':
    main()
