# One quiver-server per match across a Kubernetes cluster with Agones
# (docs/DEPLOY.md). Each GameServer runs the image with --agones: it calls
# Ready() once it listens, Health() every second while its tick loop runs,
# and Shutdown() when the match ends (no players for QUIVER_EXIT_WHEN_EMPTY).
apiVersion: agones.dev/v1
kind: Fleet
metadata:
  name: quiver
spec:
  replicas: 2
  template:
    metadata:
      labels:
        game: quiver
    spec:
      ports:
        - name: game
          portPolicy: Dynamic
          containerPort: 4433
          protocol: UDP
      health:
        # Health() comes every second; three missed in a row is unhealthy.
        initialDelaySeconds: 10
        periodSeconds: 3
        failureThreshold: 3
      template:
        spec:
          containers:
            - name: quiver-server
              image: quiver-server:latest
              args: ["--agones"]
              env:
                - name: QUIVER_SCENE
                  value: playground
                - name: QUIVER_TICK_HZ
                  value: "60"
                - name: QUIVER_MAX_CLIENTS
                  value: "64"
                - name: QUIVER_EXIT_WHEN_EMPTY
                  value: "60s"
                # Admit only players with a connect token from your backend.
                - name: QUIVER_AUTH_SECRET_FILE
                  value: /secrets/auth-secret
              volumeMounts:
                - name: secrets
                  mountPath: /secrets
                  readOnly: true
              readinessProbe:
                httpGet:
                  path: /readyz
                  port: 8080
                periodSeconds: 2
              resources:
                requests:
                  cpu: "1"
                  memory: 256Mi
                limits:
                  cpu: "2"
                  memory: 512Mi
          volumes:
            - name: secrets
              secret:
                secretName: quiver-auth
