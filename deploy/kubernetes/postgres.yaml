# An example PostgreSQL 15 for the timeline (or point the Secret's db-url at a managed one).
# One instance, its data on a volume of its own; tilf creates its tables on first start.
apiVersion: v1
kind: Secret
metadata:
  name: tilf-postgres
type: Opaque
stringData:
  password: CHANGE-ME
---
apiVersion: v1
kind: Service
metadata:
  name: tilf-postgres
spec:
  selector: {app: tilf-postgres}
  ports:
    - {name: postgres, port: 5432, targetPort: postgres}
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: tilf-postgres
spec:
  serviceName: tilf-postgres
  replicas: 1
  selector:
    matchLabels: {app: tilf-postgres}
  template:
    metadata:
      labels: {app: tilf-postgres}
    spec:
      containers:
        - name: postgres
          image: postgres:15
          env:
            - {name: POSTGRES_USER, value: tilf}
            - {name: POSTGRES_DB, value: tilf}
            - name: POSTGRES_PASSWORD
              valueFrom:
                secretKeyRef: {name: tilf-postgres, key: password}
            - {name: PGDATA, value: /var/lib/postgresql/data/pgdata}
          ports:
            - {name: postgres, containerPort: 5432}
          readinessProbe:
            exec:
              command: [pg_isready, -U, tilf, -d, tilf]
            periodSeconds: 5
          volumeMounts:
            - {name: data, mountPath: /var/lib/postgresql/data}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 10Gi
