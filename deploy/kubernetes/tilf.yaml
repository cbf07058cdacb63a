# tilf replicas on a shared PostgreSQL timeline (docs/deploy.md, Kubernetes). Before applying:
# the image (deploy/container/Containerfile), the ConfigMap tilf-scene (kubectl create configmap,
# docs/deploy.md), the ILF copied into the volume tilf-ilf, and the Secret's two values.
apiVersion: v1
kind: Secret
metadata:
  name: tilf-secrets
type: Opaque
stringData:
  db-url: postgresql://tilf:CHANGE-ME@tilf-postgres:5432/tilf
  token: CHANGE-ME-to-at-least-16-random-bytes
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: tilf-ilf
spec:
  accessModes: [ReadOnlyMany]
  resources:
    requests:
      storage: 2Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tilf
  labels: {app: tilf}
spec:
  replicas: 2
  selector:
    matchLabels: {app: tilf}
  template:
    metadata:
      labels: {app: tilf}
    spec:
      containers:
        - name: tilf
          image: tilf:latest
          args:
            - serve
            - --ilf=/ilf/room.tilf
            - --scene=/scene/studio/scene.json
            - --objects=/scene/studio/objects.json
            - --db=$(TILF_DB)
            - --bind=0.0.0.0:8080
            - --token-file=/secrets/token
            - --allow-host=tilf
            - --allow-host=tilf.default.svc.cluster.local
          env:
            - name: TILF_DB
              valueFrom:
                secretKeyRef: {name: tilf-secrets, key: db-url}
          ports:
            - {name: http, containerPort: 8080}
          # Ready once the DCP has applied the timeline as it stood at start; alive while the
          # process answers, also with the database away (a restart would not bring it back).
          readinessProbe:
            httpGet: {path: /v1/health/ready, port: http}
            periodSeconds: 5
          livenessProbe:
            httpGet: {path: /v1/health/live, port: http}
            initialDelaySeconds: 60
            periodSeconds: 10
          resources:
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 4Gi}
          volumeMounts:
            - {name: ilf, mountPath: /ilf, readOnly: true}
            - {name: scene, mountPath: /scene, readOnly: true}
            - {name: secrets, mountPath: /secrets, readOnly: true}
      volumes:
        - name: ilf
          persistentVolumeClaim: {claimName: tilf-ilf, readOnly: true}
        # objects.json names its mesh as ../meshes/torus.obj: the keys laid out as in the repo.
        - name: scene
          configMap:
            name: tilf-scene
            items:
              - {key: scene.json, path: studio/scene.json}
              - {key: objects.json, path: studio/objects.json}
              - {key: torus.obj, path: meshes/torus.obj}
        - name: secrets
          secret:
            secretName: tilf-secrets
            defaultMode: 0400
            items:
              - {key: token, path: token}
---
apiVersion: v1
kind: Service
metadata:
  name: tilf
spec:
  selector: {app: tilf}
  ports:
    - {name: http, port: 80, targetPort: http}
---
# Frames are CPU-bound: more replicas when the renders keep the cores busy.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: tilf
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: tilf}
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
